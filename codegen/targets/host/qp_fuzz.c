/* qp_fuzz.c: the embedded QP solver under hostile problems, built with ASan and UBSan.
 *
 * Each iteration draws a problem of one of several kinds (well posed, ill-conditioned, singular or
 * indefinite H, dependent, zero, tiny and huge rows, equalities and fixing rows, crossed or infinite
 * bounds, NaN and infinity in the data, every variable fixed, sizes beyond the limits), solves it
 * cold or warm, with the proximal option on or off, and checks what the contract promises: the
 * status is a declared one, x is written only on RG_QP_OK, and an OK answer is finite and meets
 * every row to the solver's own final check. Drifting sequences of one size exercise the warm
 * start. Prints the solves and statuses; exits 1 on the first broken promise.
 *
 * Usage: qp_fuzz ITERATIONS SEED [DUMP] (DUMP: where a failing problem is written, as text) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "rg_qp.h"

#define NMAX RG_QP_MAX_N
#define MMAX RG_QP_MAX_M
#define SENTINEL 12345.0

#ifdef ROUGHGEN_SINGLE
#define ROW_TOL 5e-3
#else
#define ROW_TOL 1e-6
#endif

static rg_qp_work w;
static rg_qp_real H[(NMAX + 1) * (NMAX + 1)], g[NMAX + 1], A[(MMAX + 1) * (NMAX + 1)], lo[MMAX + 1], hi[MMAX + 1];
static rg_qp_real x[NMAX + 1];
static double B[NMAX * NMAX], x0[NMAX];
static unsigned long long state = 88172645463325252ULL;
static long counts[16];

static double uniform(void) { /* xorshift64*, in [0, 1) */
  state ^= state >> 12;
  state ^= state << 25;
  state ^= state >> 27;
  return (double)((state * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

static double normal(void) {
  double u = uniform() + 1e-300, v = uniform();
  return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

static int below(int k) { return (int)(uniform() * k); }

/* H = B B' (+ ridge), with B's columns scaled by 10^(+-spread) and rank r. */
static void make_h(int n, int r, double spread, double ridge) {
  int i, j, k;
  for (i = 0; i < n; ++i)
    for (k = 0; k < n; ++k) B[i * n + k] = k < r ? normal() * pow(10.0, spread * (2 * uniform() - 1)) : 0.0;
  for (i = 0; i < n; ++i)
    for (j = 0; j < n; ++j) {
      double s = i == j ? ridge : 0.0;
      for (k = 0; k < n; ++k) s += B[i * n + k] * B[j * n + k];
      H[i * n + j] = (rg_qp_real)s;
    }
}

/* Rows around a point x0 (so that most problems are feasible), some one-sided, some equalities. */
static void make_rows(int n, int m, double row_spread) {
  int i, k;
  for (k = 0; k < n; ++k) x0[k] = 0.3 * normal();
  for (i = 0; i < m; ++i) {
    double ax = 0, sc = pow(10.0, row_spread * (2 * uniform() - 1));
    for (k = 0; k < n; ++k) {
      A[i * n + k] = (rg_qp_real)(uniform() < 0.25 ? 0.0 : normal() * sc);
      ax += A[i * n + k] * x0[k];
    }
    lo[i] = (rg_qp_real)(ax - uniform() * sc);
    hi[i] = (rg_qp_real)(ax + uniform() * sc);
    if (uniform() < 0.25) lo[i] = (rg_qp_real)-1e30;
    if (uniform() < 0.1) hi[i] = (rg_qp_real)1e30;
    if (uniform() < 0.15) lo[i] = hi[i] = (rg_qp_real)ax;
  }
}

/* The hostile touches of one kind of problem. */
static void spoil(int kind, int n, int m) {
  int i, k, r = m > 0 ? below(m) : 0;
  switch (kind) {
    case 4: /* dependent rows: copies, multiples, sums */
      for (i = 1; i < m; ++i)
        if (uniform() < 0.4) {
          int src = below(i);
          double f = uniform() < 0.5 ? 1.0 : normal();
          for (k = 0; k < n; ++k) A[i * n + k] = (rg_qp_real)(f * A[src * n + k]);
          lo[i] = f > 0 ? (rg_qp_real)(f * lo[src]) : (rg_qp_real)(f * hi[src]);
          hi[i] = f > 0 ? (rg_qp_real)(f * hi[src]) : (rg_qp_real)(f * lo[src]);
          if (!(lo[i] <= hi[i])) lo[i] = hi[i];
        }
      break;
    case 5: /* zero, tiny and huge rows */
      for (i = 0; i < m; ++i) {
        double f = uniform() < 0.3 ? 0.0 : (uniform() < 0.5 ? 1e-150 : 1e150);
        if (uniform() < 0.5) continue;
        for (k = 0; k < n; ++k) A[i * n + k] = (rg_qp_real)(A[i * n + k] * f);
      }
      break;
    case 6: /* fixing rows: one non-zero and equal bounds */
      for (i = 0; i < m; ++i)
        if (uniform() < 0.5) {
          int c = below(n);
          for (k = 0; k < n; ++k) A[i * n + k] = 0;
          A[i * n + c] = (rg_qp_real)(uniform() < 0.2 ? 1e-300 : normal());
          lo[i] = hi[i] = (rg_qp_real)normal();
        }
      break;
    case 7: /* crossed, infinite and NaN bounds */
      if (m == 0) break;
      if (uniform() < 0.3) lo[r] = hi[r] + 1;
      else if (uniform() < 0.3) lo[r] = (rg_qp_real)INFINITY;
      else if (uniform() < 0.5) hi[r] = (rg_qp_real)-INFINITY;
      else lo[r] = (rg_qp_real)NAN;
      break;
    case 8: /* NaN and infinity in the data */
      k = below(3);
      if (k == 0) H[below(n) * n + below(n)] = uniform() < 0.5 ? (rg_qp_real)NAN : (rg_qp_real)INFINITY;
      if (k == 1) g[below(n)] = (rg_qp_real)NAN;
      if (k == 2 && m > 0) A[r * n + below(n)] = (rg_qp_real)INFINITY;
      break;
    case 9: /* far-off unconstrained minimum and a tiny H */
      for (k = 0; k < n; ++k) g[k] = (rg_qp_real)(g[k] * 1e25);
      if (uniform() < 0.5)
        for (k = 0; k < n * n; ++k) H[k] = (rg_qp_real)(H[k] * 1e-30);
      break;
    case 10: /* every variable fixed */
      for (i = 0; i < n && i < m; ++i) {
        for (k = 0; k < n; ++k) A[i * n + k] = 0;
        A[i * n + i] = (rg_qp_real)(1 + uniform());
        lo[i] = hi[i] = (rg_qp_real)normal();
      }
      break;
    default:
      break;
  }
}

/* Whether an OK answer meets every row to the solver's final check (ROW_TOL of |a|_1 |x|_inf + |b|). */
static int answer_holds(int n, int m) {
  int i, k;
  double xmax = 0;
  for (k = 0; k < n; ++k) {
    if (!(x[k] == x[k] && x[k] - x[k] == 0)) return 0;
    xmax = fabs(x[k]) > xmax ? fabs(x[k]) : xmax;
  }
  for (i = 0; i < m; ++i) {
    double ax = 0, asum = 0, b = 0, scale;
    for (k = 0; k < n; ++k) ax += (double)A[i * n + k] * x[k], asum += fabs((double)A[i * n + k]);
    if (lo[i] > -RG_QP_INF) b = fabs(lo[i]);
    if (hi[i] < RG_QP_INF && fabs(hi[i]) > b) b = fabs(hi[i]);
    scale = asum * xmax + b;
    if (asum == 0) continue;
    if ((lo[i] > -RG_QP_INF && lo[i] - ax > ROW_TOL * scale) || (hi[i] < RG_QP_INF && ax - hi[i] > ROW_TOL * scale))
      return 0;
  }
  return 1;
}

static const char *dump_path;

/* The problem as it was given, for a failure to be replayed (n, m, then H, g, A, lo, hi as doubles). */
static void dump(int n, int m) {
  FILE *f;
  int k;
  if (!dump_path || !(f = fopen(dump_path, "wb"))) return;
  fprintf(f, "%d %d\n", n, m);
  for (k = 0; k < n * n; ++k) fprintf(f, "%.17g\n", (double)H[k]);
  for (k = 0; k < n; ++k) fprintf(f, "%.17g\n", (double)g[k]);
  for (k = 0; k < m * n; ++k) fprintf(f, "%.17g\n", (double)A[k]);
  for (k = 0; k < m; ++k) fprintf(f, "%.17g\n", (double)lo[k]);
  for (k = 0; k < m; ++k) fprintf(f, "%.17g\n", (double)hi[k]);
  fclose(f);
}

static int solve_and_check(long it, int kind, int n, int m, int warm) {
  int k, status;
  for (k = 0; k <= NMAX; ++k) x[k] = (rg_qp_real)SENTINEL;
  status = rg_qp_solve(&w, n, m, H, g, A, lo, hi, warm, 0, x);
  if (status < 0 || status >= 16) {
    printf("iteration %ld (kind %d, n %d, m %d): undeclared status %d\n", it, kind, n, m, status);
    return 1;
  }
  counts[status] += 1;
  if (status != RG_QP_OK) {
    for (k = 0; k <= NMAX; ++k)
      if (x[k] != (rg_qp_real)SENTINEL) {
        printf("iteration %ld (kind %d): status %d but x written\n", it, kind, status);
        return 1;
      }
    return 0;
  }
  if (!answer_holds(n, m)) {
    printf("iteration %ld (kind %d, n %d, m %d, warm %d): OK but a row is missed\n", it, kind, n, m, warm);
    dump(n, m);
    return 1;
  }
  return 0;
}

int main(int argc, char **argv) {
  long it, iterations = argc > 1 ? atol(argv[1]) : 1000, solves = 0;
  int k;
  state += argc > 2 ? (unsigned long long)atol(argv[2]) * 7919ULL : 0;
  dump_path = argc > 3 ? argv[3] : NULL;
  for (it = 0; it < iterations; ++it) {
    int kind = (int)(it % 12), n = 1 + below(NMAX), m = below(MMAX + 1), warm = uniform() < 0.5;
    double spread = kind == 1 ? 6.0 : 0.5;
    int rank = kind == 2 ? below(n) : n;
    if (kind == 11) { /* sizes beyond the limits, and none */
      n = uniform() < 0.5 ? NMAX + 1 : 0;
      m = below(MMAX + 2);
    }
    if (n < 1 || n > NMAX || m > MMAX) {
      k = rg_qp_solve(&w, n, m, H, g, A, lo, hi, warm, 0, x);
      if (k != RG_QP_BAD_SIZE) {
        printf("iteration %ld: n %d, m %d gave %d, not BAD_SIZE\n", it, n, m, k);
        return 1;
      }
      counts[k] += 1;
      ++solves;
      continue;
    }
    rg_qp_set_proximal(&w, uniform() < 0.33 ? (rg_qp_real)1e-7 : 0, 40);
    make_h(n, rank, spread, kind == 3 ? -1.0 : (uniform() < 0.5 ? 1e-3 : 0.0));
    for (k = 0; k < n; ++k) g[k] = (rg_qp_real)normal();
    make_rows(n, m, kind == 5 ? 3.0 : 0.5);
    spoil(kind, n, m);
    if (solve_and_check(it, kind, n, m, warm)) return 1;
    ++solves;
    if (kind == 0 || kind == 6) { /* a drifting sequence of the same size, warm-started */
      int t, i;
      for (t = 0; t < 8; ++t) {
        for (k = 0; k < n; ++k) g[k] = (rg_qp_real)(g[k] + 0.05 * normal());
        for (i = 0; i < m; ++i)
          if (lo[i] != hi[i] && lo[i] > -RG_QP_INF) lo[i] = (rg_qp_real)(lo[i] + 0.01 * normal());
        if (solve_and_check(it, kind, n, m, 1)) return 1;
        ++solves;
      }
    }
  }
  printf("%ld solves:", solves);
  for (k = 0; k < 16; ++k)
    if (counts[k]) printf(" status %d x%ld", k, counts[k]);
  printf("\n");
  return 0;
}
