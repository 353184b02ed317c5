/* rg_loop.c: fixed-rate loop with deadline-miss and status accounting. */
#include "rg_loop.h"

void rg_loop_init(rg_loop *loop, uint32_t period_us) {
  int i;
  loop->period_us = period_us;
  loop->ticks = 0;
  loop->deadline_misses = 0;
  loop->max_tick_us = 0;
  for (i = 0; i <= RG_N_STATUS; ++i) loop->status_count[i] = 0;
}

uint32_t rg_loop_run(rg_loop *loop, uint32_t n, rg_tick_fn fn, void *ctx) {
  uint32_t k, failed = 0;
  uint32_t deadline = rg_port_now_us() + loop->period_us;
  for (k = 0; k < n; ++k) {
    uint32_t start = rg_port_now_us();
    int status = fn(ctx, k);
    uint32_t end = rg_port_now_us();
    uint32_t took = end - start;
    if (took > loop->max_tick_us) loop->max_tick_us = took;
    if (status >= 0 && status < RG_N_STATUS) {
      loop->status_count[status]++;
    } else {
      loop->status_count[RG_N_STATUS]++;
    }
    if (status != 0) failed++;
    loop->ticks++;
    /* Wrap-safe comparison: a positive signed difference means we are late. */
    if ((int32_t)(end - deadline) > 0) {
      loop->deadline_misses++;
      deadline = end + loop->period_us; /* re-phase instead of bursting to catch up */
    } else {
      rg_port_wait_until_us(deadline);
      deadline += loop->period_us;
    }
  }
  return failed;
}

void rg_write_u32(uint32_t v) {
  char buf[11];
  int i = 10;
  buf[i] = '\0';
  do {
    buf[--i] = (char)('0' + v % 10u);
    v /= 10u;
  } while (v != 0u && i > 0);
  rg_port_write(&buf[i]);
}

void rg_write_hex(uint64_t v, int digits) {
  static const char hex[] = "0123456789abcdef";
  char buf[17];
  int i;
  if (digits > 16) digits = 16;
  for (i = digits - 1; i >= 0; --i) {
    buf[i] = hex[v & 0xfu];
    v >>= 4;
  }
  buf[digits] = '\0';
  rg_port_write(buf);
}
