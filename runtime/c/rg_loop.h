/* rg_loop.h: the fixed-rate control loop shared by every port.
 *
 * A port supplies a microsecond clock, a way to wait, a text sink and an exit.
 * The loop calls one tick function per period, counts deadline misses and the
 * status codes the tick returns (a controller step's own status). C99, no
 * allocation, no I/O beyond rg_port_write. */
#ifndef RG_LOOP_H
#define RG_LOOP_H

#include <stdint.h>

/* RG_N_STATUS, the number of the generated code's status codes (see <model>.h),
 * comes from roughgen's contract, rendered into rg_loop_contract.h beside this
 * file. status_count[k] counts the ticks that returned k; a code outside
 * 0..RG_N_STATUS-1 counts in the last slot. */
#include "rg_loop_contract.h"

typedef struct {
  uint32_t period_us;       /* loop period */
  uint32_t ticks;           /* ticks run */
  uint32_t deadline_misses; /* ticks that ended after their deadline */
  uint32_t status_count[RG_N_STATUS + 1]; /* per code; last slot: any other code */
  uint32_t max_tick_us;     /* longest tick */
} rg_loop;

/* A tick: run the controller once; returns its status code. */
typedef int (*rg_tick_fn)(void *ctx, uint32_t tick);

/* Port interface. */
uint32_t rg_port_now_us(void);
void rg_port_wait_until_us(uint32_t t_us);
void rg_port_write(const char *s);
void rg_port_exit(int code);

void rg_loop_init(rg_loop *loop, uint32_t period_us);
/* Run n ticks at the loop's period. Returns the number of ticks whose status was not 0. */
uint32_t rg_loop_run(rg_loop *loop, uint32_t n, rg_tick_fn fn, void *ctx);

/* Text helpers that need no printf: unsigned decimal and fixed-width hex. */
void rg_write_u32(uint32_t v);
void rg_write_hex(uint64_t v, int digits);

#endif /* RG_LOOP_H */
