/* Timing harness for the biped's whole-body control tick, built by bench/wbc.py.
 *
 * usage: wbc_tick INPUTS PASSES
 * INPUTS holds, per logged tick of a walk, q (19), v (18), ref (34) and tau_prev (12) as doubles.
 * Every pass resets the solver's warm start and replays the ticks in order, timing each
 * biped_wbc_step() (QP assembly + solve + torques) and, in a second loop, biped_wbc_qp() alone.
 * Prints one JSON object with every tick's ns and the solver's iteration counts. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "biped_wbc.h"

#define PER_TICK (19 + 18 + 34 + 12)
#define MAX_TICKS 20000

static double data[MAX_TICKS][PER_TICK];
static biped_wbc_qp_in in[MAX_TICKS];
static biped_wbc_out out;
static biped_wbc_qp_out qp_out;
static volatile double sink;

static long long now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

int main(int argc, char **argv) {
  FILE *f;
  long n = 0, i, k, passes, p;
  int bad = 0;
  if (argc != 3) {
    fprintf(stderr, "usage: %s INPUTS PASSES\n", argv[0]);
    return 2;
  }
  f = fopen(argv[1], "rb");
  if (!f) {
    fprintf(stderr, "cannot open %s\n", argv[1]);
    return 2;
  }
  while (n < MAX_TICKS && fread(data[n], sizeof(double), PER_TICK, f) == PER_TICK) ++n;
  fclose(f);
  passes = atol(argv[2]);
  for (i = 0; i < n; ++i) {
    for (k = 0; k < 19; ++k) in[i].q[k] = (biped_real)data[i][k];
    for (k = 0; k < 18; ++k) in[i].v[k] = (biped_real)data[i][19 + k];
    for (k = 0; k < 34; ++k) in[i].ref[k] = (biped_real)data[i][37 + k];
    for (k = 0; k < 12; ++k) in[i].tau_prev[k] = (biped_real)data[i][71 + k];
  }
  printf("{\"ticks\": %ld, \"passes\": %ld, \"tick_ns\": [", n, passes);
  for (p = 0; p < passes; ++p) {
    biped_wbc_reset();
    for (i = 0; i < n; ++i) {
      long long t0 = now_ns(), t1;
      bad |= biped_wbc_step(&in[i], &out) != BIPED_OK;
      t1 = now_ns();
      sink = out.tau[0];
      printf("%s%lld", (p || i) ? "," : "", t1 - t0);
    }
  }
  printf("], \"iterations\": [");
  biped_wbc_reset();
  for (i = 0; i < n; ++i) {
    bad |= biped_wbc_step(&in[i], &out) != BIPED_OK;
    printf("%s%d", i ? "," : "", out.qp_iterations);
  }
  printf("], \"assembly_ns\": [");
  for (p = 0; p < passes; ++p) {
    for (i = 0; i < n; ++i) {
      long long t0 = now_ns(), t1;
      bad |= biped_wbc_qp(&in[i], &qp_out) != BIPED_OK;
      t1 = now_ns();
      sink = qp_out.g[0];
      printf("%s%lld", (p || i) ? "," : "", t1 - t0);
    }
  }
  printf("], \"failed\": %d}\n", bad);
  return 0;
}
