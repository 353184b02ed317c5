/* Host (POSIX) port of the runtime loop: monotonic clock, nanosleep, stdout. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "rg_loop.h"

uint32_t rg_port_now_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (uint32_t)((uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u);
}

void rg_port_wait_until_us(uint32_t t_us) {
  int32_t left = (int32_t)(t_us - rg_port_now_us());
  if (left > 0) {
    struct timespec ts;
    ts.tv_sec = left / 1000000;
    ts.tv_nsec = (long)(left % 1000000) * 1000L;
    nanosleep(&ts, NULL);
  }
}

void rg_port_write(const char *s) { fputs(s, stdout); }

void rg_port_exit(int code) {
  fflush(stdout);
  exit(code);
}

void rg_port_init(void) {}

/* The host has no instruction counter: cycles read zero and calibration is a no-op. */
uint32_t rg_port_cycles(void) { return 0; }

uint32_t rg_port_calibrate(uint32_t iterations) {
  (void)iterations;
  return 0;
}
