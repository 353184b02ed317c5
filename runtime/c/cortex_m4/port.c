/* Cortex-M4 port for QEMU mps2-an386: SysTick time base, semihosting output and exit. */
#include <stdint.h>

#include "rg_loop.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYSCLK_HZ 25000000u /* MPS2 AN386 core clock */

static volatile uint32_t ms_ticks;

void SysTick_Handler(void) { ms_ticks++; }

static int semihost(int op, const void *arg) {
  register int r0 __asm__("r0") = op;
  register const void *r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void rg_port_init(void) {
  SYST_RVR = SYSCLK_HZ / 1000u - 1u;
  SYST_CVR = 0;
  SYST_CSR = 7u; /* processor clock, interrupt, enable */
  while (SYST_CVR == 0u) {
    /* wait for the first reload so that readings start at the top of a period */
  }
}

uint32_t rg_port_now_us(void) {
  uint32_t ms, val;
  do {
    ms = ms_ticks;
    val = SYST_CVR;
  } while (ms != ms_ticks);
  return ms * 1000u + (SYST_RVR - val) / (SYSCLK_HZ / 1000000u);
}

void rg_port_wait_until_us(uint32_t t_us) {
  while ((int32_t)(t_us - rg_port_now_us()) > 0) {
    __asm__ volatile("wfi"); /* SysTick wakes us every millisecond */
  }
}

void rg_port_write(const char *s) { semihost(0x04, s); /* SYS_WRITE0 */ }

void rg_port_exit(int code) {
  /* SYS_EXIT with ADP_Stopped_ApplicationExit; QEMU takes the subcode from the block. */
  static uint32_t block[2];
  block[0] = 0x20026u;
  block[1] = (uint32_t)code;
  semihost(0x20, block); /* SYS_EXIT_EXTENDED */
  semihost(0x18, (const void *)0x20026u);
  for (;;) {
  }
}

/* Monotonic cycle count in SysTick ticks (25 MHz), continuous across the 1 ms reloads. */
uint32_t rg_port_cycles(void) {
  uint32_t ms, val;
  do {
    ms = ms_ticks;
    val = SYST_CVR;
  } while (ms != ms_ticks);
  return ms * (SYSCLK_HZ / 1000u) + (SYST_RVR - val);
}

/* Cycles taken by a loop of known length (2 instructions per iteration): with
 * QEMU's -icount this converts cycle counts into instruction counts. */
uint32_t rg_port_calibrate(uint32_t iterations) {
  uint32_t c0 = rg_port_cycles();
  __asm__ volatile(
      "mov r0, %0\n"
      "1: subs r0, r0, #1\n"
      "bne 1b\n"
      :
      : "r"(iterations)
      : "r0", "cc");
  return rg_port_cycles() - c0;
}
