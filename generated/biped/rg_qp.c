/* rg_qp.c: dense dual active-set QP solver (see rg_qp.h). */
#include "rg_qp.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

/* Tolerances, all relative (a problem and the same problem scaled by 1e-12 take the same path):
 *   PRIMAL  a row is violated when it misses its bound by more than PRIMAL times the scale of the
 *           terms that make it (the iterate's norm and the bound's magnitude, in the row's units);
 *   DUAL    a multiplier is negative below -DUAL times the largest active multiplier;
 *   PIVOT   a row depends on the active rows when less than PIVOT of its (unit) norm squared is left;
 *   CHOL    H is not positive definite when a Cholesky pivot falls to CHOL times its diagonal entry;
 *   CHECK   the answer's final check in x-space: each row within CHECK of its scale;
 *   PROX    the proximal iteration has converged when what its step leaves of the original problem's
 *           stationarity, eps |x_k+1 - x_k|, is within PROX of the gradient's terms, |H||x| + |g|;
 *   ILL     H is ill-conditioned (the proximal option takes over) below a pivot of ILL of its diagonal;
 *   EPS     the unit roundoff. */
#ifdef ROUGHGEN_SINGLE
#define QP_SQRT(x) sqrtf(x)
#define QP_FABS(x) fabsf(x)
#define QP_PRIMAL 2e-6f
#define QP_DUAL 1e-6f
#define QP_PIVOT 1e-6f
#define QP_CHOL 1e-6f
#define QP_CHECK 1e-3f
#define QP_PROX 1e-6f
#define QP_ILL 1e-5f
#define QP_EPS 6e-8f
typedef uint32_t qp_bits;
#else
#define QP_SQRT(x) sqrt(x)
#define QP_FABS(x) fabs(x)
#define QP_PRIMAL 1e-9
#define QP_DUAL 1e-13
#define QP_PIVOT 1e-12
#define QP_CHOL 1e-14
#define QP_CHECK 1e-8
#define QP_PROX 1e-12
#define QP_ILL 1e-8
#define QP_EPS 1.1e-16
typedef uint64_t qp_bits;
#endif

#define N_ RG_QP_MAX_N
/* "far": a factor beyond which one magnitude dwarfs another (an iterate that could close a gap, a
 * fixed variable's terms against a row's bounds) */
#define QP_FAR ((rg_qp_real)1e3)
/* a row's bounds (w->bnd) */
#define HAS_LO 1
#define HAS_HI 2
#define IS_EQ 4
/* a row's state (w->state): inactive, active at a bound (the active entry's sgn says which),
 * zero (a_i = 0 and 0 within its bounds), redundant (it depends on the active rows and holds), or
 * settled; the final check in x-space holds every row to its bounds whatever its state */
#define ACTIVE 1
#define ZERO 2
#define REDUNDANT 3
#define SETTLED 4 /* entered on a miss of rounding size and left with a negative multiplier: out for the solve */

/* The parts of a solve: qp_part(w, p) says that what follows is part p, and, with a clock, adds the
 * cycles since the last mark to the part that ends. */
#ifdef RG_QP_CLOCK
uint32_t RG_QP_CLOCK(void);
static void qp_part(rg_qp_work *w, int part) {
  uint32_t now = RG_QP_CLOCK();
  w->part_cycles[w->part] += now - w->mark;
  w->mark = now;
  w->part = part;
}
#define QP_NOW() RG_QP_CLOCK()
#else
static void qp_part(rg_qp_work *w, int part) { w->part = part; }
#define QP_NOW() 0u
#endif

static int qp_finite(rg_qp_real x) { return x == x && x - x == 0; }
static rg_qp_real qp_max(rg_qp_real a, rg_qp_real b) { return a > b ? a : b; }

/* 1 if the n entries from p (stride 1) are all finite: x - x is 0 for a finite x and NaN otherwise. */
static int all_finite(const rg_qp_real *p, int n) {
  rg_qp_real s = 0;
  int k;
  for (k = 0; k < n; ++k) s += p[k] - p[k];
  return s == 0;
}

/* The kernels where nearly all the solver's time goes: inner products (one row, or two or four
 * rows with one vector, the vector read once) and updates y += sum c_r x_r (one, two or four rows,
 * y read and written once). On a core with SSE2 (every x86-64) the double build works on pairs of
 * entries; elsewhere (the Cortex-M4F, single precision) the same loops are scalar. dot keeps four
 * sums, added pairwise at the end, in both: a core that pipelines its adds keeps four in flight. */
#if defined(__SSE2__) && !defined(ROUGHGEN_SINGLE)
#include <emmintrin.h>

static rg_qp_real dot(const rg_qp_real *a, const rg_qp_real *b, int n) {
  __m128d s01 = _mm_setzero_pd(), s23 = _mm_setzero_pd();
  double h[2], q[2];
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    s01 = _mm_add_pd(s01, _mm_mul_pd(_mm_loadu_pd(&a[k]), _mm_loadu_pd(&b[k])));
    s23 = _mm_add_pd(s23, _mm_mul_pd(_mm_loadu_pd(&a[k + 2]), _mm_loadu_pd(&b[k + 2])));
  }
  _mm_storeu_pd(h, s01);
  _mm_storeu_pd(q, s23);
  for (; k < n; ++k) h[0] += a[k] * b[k];
  return (h[0] + h[1]) + (q[0] + q[1]);
}

static void dot2(const rg_qp_real *a, const rg_qp_real *b, const rg_qp_real *y, int n, rg_qp_real *out) {
  __m128d sa = _mm_setzero_pd(), sb = sa;
  double h[4];
  int k = 0;
  for (; k + 2 <= n; k += 2) {
    __m128d yk = _mm_loadu_pd(&y[k]);
    sa = _mm_add_pd(sa, _mm_mul_pd(_mm_loadu_pd(&a[k]), yk));
    sb = _mm_add_pd(sb, _mm_mul_pd(_mm_loadu_pd(&b[k]), yk));
  }
  _mm_storeu_pd(&h[0], sa), _mm_storeu_pd(&h[2], sb);
  if (k < n) h[0] += a[k] * y[k], h[2] += b[k] * y[k];
  out[0] = h[0] + h[1], out[1] = h[2] + h[3];
}

static void dot4(const rg_qp_real *a, const rg_qp_real *b, const rg_qp_real *c, const rg_qp_real *d,
                 const rg_qp_real *y, int n, rg_qp_real *out) {
  __m128d sa = _mm_setzero_pd(), sb = sa, sc = sa, sd = sa;
  double h[8];
  int k = 0;
  for (; k + 2 <= n; k += 2) {
    __m128d yk = _mm_loadu_pd(&y[k]);
    sa = _mm_add_pd(sa, _mm_mul_pd(_mm_loadu_pd(&a[k]), yk));
    sb = _mm_add_pd(sb, _mm_mul_pd(_mm_loadu_pd(&b[k]), yk));
    sc = _mm_add_pd(sc, _mm_mul_pd(_mm_loadu_pd(&c[k]), yk));
    sd = _mm_add_pd(sd, _mm_mul_pd(_mm_loadu_pd(&d[k]), yk));
  }
  _mm_storeu_pd(&h[0], sa), _mm_storeu_pd(&h[2], sb), _mm_storeu_pd(&h[4], sc), _mm_storeu_pd(&h[6], sd);
  if (k < n) h[0] += a[k] * y[k], h[2] += b[k] * y[k], h[4] += c[k] * y[k], h[6] += d[k] * y[k];
  out[0] = h[0] + h[1], out[1] = h[2] + h[3], out[2] = h[4] + h[5], out[3] = h[6] + h[7];
}

/* y += a x over n entries (y does not overlap the rows it is updated by, here and below) */
static void axpy(rg_qp_real *restrict y, rg_qp_real a, const rg_qp_real *restrict x, int n) {
  __m128d av = _mm_set1_pd(a);
  int k = 0;
  for (; k + 2 <= n; k += 2) _mm_storeu_pd(&y[k], _mm_add_pd(_mm_loadu_pd(&y[k]), _mm_mul_pd(av, _mm_loadu_pd(&x[k]))));
  if (k < n) y[k] += a * x[k];
}

/* y += a x + b v */
static void axpy2(rg_qp_real *restrict y, rg_qp_real a, const rg_qp_real *restrict x, rg_qp_real b,
                  const rg_qp_real *restrict v, int n) {
  __m128d av = _mm_set1_pd(a), bv = _mm_set1_pd(b);
  int k = 0;
  for (; k + 2 <= n; k += 2) {
    __m128d s = _mm_add_pd(_mm_mul_pd(av, _mm_loadu_pd(&x[k])), _mm_mul_pd(bv, _mm_loadu_pd(&v[k])));
    _mm_storeu_pd(&y[k], _mm_add_pd(_mm_loadu_pd(&y[k]), s));
  }
  if (k < n) y[k] += a * x[k] + b * v[k];
}

/* y += sum_r c[r] x[r] over four rows */
static void axpy4(rg_qp_real *restrict y, const rg_qp_real *c, const rg_qp_real *const *x, int n) {
  __m128d c0 = _mm_set1_pd(c[0]), c1 = _mm_set1_pd(c[1]), c2 = _mm_set1_pd(c[2]), c3 = _mm_set1_pd(c[3]);
  int k = 0;
  for (; k + 2 <= n; k += 2) {
    __m128d s = _mm_add_pd(_mm_mul_pd(c0, _mm_loadu_pd(&x[0][k])), _mm_mul_pd(c1, _mm_loadu_pd(&x[1][k])));
    __m128d t = _mm_add_pd(_mm_mul_pd(c2, _mm_loadu_pd(&x[2][k])), _mm_mul_pd(c3, _mm_loadu_pd(&x[3][k])));
    _mm_storeu_pd(&y[k], _mm_add_pd(_mm_loadu_pd(&y[k]), _mm_add_pd(s, t)));
  }
  if (k < n) y[k] += (c[0] * x[0][k] + c[1] * x[1][k]) + (c[2] * x[2][k] + c[3] * x[3][k]);
}

#else /* scalar */

static rg_qp_real dot(const rg_qp_real *a, const rg_qp_real *b, int n) {
  rg_qp_real s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    s0 += a[k] * b[k];
    s1 += a[k + 1] * b[k + 1];
    s2 += a[k + 2] * b[k + 2];
    s3 += a[k + 3] * b[k + 3];
  }
  for (; k < n; ++k) s0 += a[k] * b[k];
  return (s0 + s1) + (s2 + s3);
}

static void dot2(const rg_qp_real *a, const rg_qp_real *b, const rg_qp_real *y, int n, rg_qp_real *out) {
  rg_qp_real s0 = 0, s1 = 0;
  int k;
  for (k = 0; k < n; ++k) s0 += a[k] * y[k], s1 += b[k] * y[k];
  out[0] = s0, out[1] = s1;
}

static void dot4(const rg_qp_real *a, const rg_qp_real *b, const rg_qp_real *c, const rg_qp_real *d,
                 const rg_qp_real *y, int n, rg_qp_real *out) {
  rg_qp_real s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  int k;
  for (k = 0; k < n; ++k) {
    rg_qp_real yk = y[k];
    s0 += a[k] * yk;
    s1 += b[k] * yk;
    s2 += c[k] * yk;
    s3 += d[k] * yk;
  }
  out[0] = s0, out[1] = s1, out[2] = s2, out[3] = s3;
}

static void axpy(rg_qp_real *restrict y, rg_qp_real a, const rg_qp_real *restrict x, int n) {
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    y[k] += a * x[k];
    y[k + 1] += a * x[k + 1];
    y[k + 2] += a * x[k + 2];
    y[k + 3] += a * x[k + 3];
  }
  for (; k < n; ++k) y[k] += a * x[k];
}

static void axpy2(rg_qp_real *restrict y, rg_qp_real a, const rg_qp_real *restrict x, rg_qp_real b,
                  const rg_qp_real *restrict v, int n) {
  int k;
  for (k = 0; k < n; ++k) y[k] += a * x[k] + b * v[k];
}

static void axpy4(rg_qp_real *restrict y, const rg_qp_real *c, const rg_qp_real *const *x, int n) {
  int k;
  for (k = 0; k < n; ++k) y[k] += (c[0] * x[0][k] + c[1] * x[1][k]) + (c[2] * x[2][k] + c[3] * x[3][k]);
}
#endif

/* The first entry of a (n entries) that is not zero (n if none): four at a time on the raw bits,
 * where a zero of either sign is all zeros but for the sign bit (a NaN is not zero). */
static int lead_of(const rg_qp_real *a, int n) {
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    qp_bits b[4];
    memcpy(b, &a[k], sizeof b);
    if (((b[0] | b[1] | b[2] | b[3]) << 1) != 0) break;
  }
  while (k < n && a[k] == 0) ++k;
  return k;
}

/* a.z, with |a|_1 in *asum and sum |a_k z_k| in *terms, in one pass over the row. */
static rg_qp_real row_terms(const rg_qp_real *a, const rg_qp_real *z, int n, rg_qp_real *asum, rg_qp_real *terms) {
  rg_qp_real s = 0, t = 0, u = 0;
  int k;
  for (k = 0; k < n; ++k) {
    rg_qp_real p = a[k] * z[k];
    s += p;
    t += QP_FABS(p);
    u += QP_FABS(a[k]);
  }
  *asum = u;
  *terms = t;
  return s;
}

/* y = T^-1 y for T lower triangular (rows at stride N_ from T), unit diagonal when rd is null, else
 * 1/rd: by rows, two per pass over y. */
static void row_solve(rg_qp_real *y, const rg_qp_real *T, int n, const rg_qp_real *rd) {
  int i = 0;
  for (; i + 2 <= n; i += 2) {
    const rg_qp_real *ti = &T[i * N_], *tj = ti + N_;
    rg_qp_real s[2], yi, yj;
    dot2(ti, tj, y, i, s);
    yi = y[i] - s[0];
    if (rd) yi *= rd[i];
    y[i] = yi;
    yj = y[i + 1] - s[1] - tj[i] * yi;
    if (rd) yj *= rd[i + 1];
    y[i + 1] = yj;
  }
  if (i < n) {
    y[i] -= dot(&T[i * N_], y, i);
    if (rd) y[i] *= rd[i];
  }
}

/* y = T'^-1 y for T lower triangular (rows at stride N_), unit diagonal when rd is null, else
 * 1/rd: by columns of T' (T's rows read in order), two per pass over y. */
static void column_solve(rg_qp_real *y, const rg_qp_real *T, int n, const rg_qp_real *rd) {
  int i = n - 1;
  for (; i >= 1; i -= 2) {
    const rg_qp_real *ti = &T[i * N_], *tj = ti - N_;
    rg_qp_real yi = rd ? y[i] * rd[i] : y[i], yj;
    y[i] = yi;
    yj = y[i - 1] - yi * ti[i - 1];
    if (rd) yj *= rd[i - 1];
    y[i - 1] = yj;
    axpy2(y, -yi, ti, -yj, tj, i - 1);
  }
  if (i == 0 && rd) y[0] *= rd[0];
}

static rg_qp_real abs_dot(const rg_qp_real *a, const rg_qp_real *b, int n) {
  rg_qp_real s = 0;
  int k;
  for (k = 0; k < n; ++k) s += QP_FABS(a[k] * b[k]);
  return s;
}

static rg_qp_real abs_sum(const rg_qp_real *a, int n) {
  rg_qp_real s = 0;
  int k;
  for (k = 0; k < n; ++k) s += QP_FABS(a[k]);
  return s;
}

/* Entries of a row of M before its lead are zero (L^-1 is lower triangular): products of two rows,
 * or of a row and a vector, start at the later lead, so a bound on one variable costs its tail only. */
static int later(int a, int b) { return a > b ? a : b; }

static rg_qp_real row_dot(const rg_qp_work *w, int a, int b) {
  int k0 = later(w->lead[a], w->lead[b]);
  return dot(&w->M[a * w->n + k0], &w->M[b * w->n + k0], w->n - k0);
}

static rg_qp_real row_vec(const rg_qp_work *w, int a, const rg_qp_real *y) {
  int k0 = w->lead[a];
  return dot(&w->M[a * w->n + k0], &y[k0], w->n - k0);
}

static rg_qp_real sign_of(signed char sgn) { return (rg_qp_real)(1 - 2 * (sgn < 0)); } /* no branch on the sign */

/* The right-hand side of active entry k in the Gram system: s m.u <= beta, beta = dhi or -dlo. */
static rg_qp_real beta(const rg_qp_work *w, int k) {
  int r = w->act[k];
  return w->sgn[k] < 0 ? -w->dlo[r] : w->dhi[r];
}

static int is_eq(const rg_qp_work *w, int r) { return (w->bnd[r] & IS_EQ) != 0; }

/* Solve (F D F') y = rhs in place (the active entries). */
static void gram_solve(const rg_qp_work *w, rg_qp_real *y) {
  int i, na = w->n_act;
  row_solve(y, w->F, na, 0);
  for (i = 0; i < na; ++i) y[i] *= w->rD[i];
  column_solve(y, w->F, na, 0);
}

/* lam* = G^-1 (-beta): the multipliers of the active entries held at their bounds. */
static void active_multipliers(rg_qp_work *w) {
  int k, na = w->n_act;
  /* F fw = -beta is kept between calls: appending an entry leaves the first ones as they are, and
   * removing entry j changes F from row j only (w->fw_ok: how many entries hold), so an iteration
   * that added a row solves one new entry here instead of all of them */
  for (k = w->fw_ok; k < na; ++k) w->fw[k] = -beta(w, k) - dot(&w->F[k * N_], w->fw, k);
  w->fw_ok = na;
  for (k = 0; k < na; ++k) w->lam_star[k] = w->fw[k] * w->rD[k];
  column_solve(w->lam_star, w->F, na, 0);
}

/* Append row i with sign sgn to the active set. Returns 0, or 1 if the row depends on the active
 * rows (then w->tmp holds c with s m_i = sum c_k s_k m_k, w->tmp2[0] what is left of its norm
 * squared, and nothing is appended). */
static int add_row(rg_qp_work *w, int i, signed char sgn) {
  int k, p, na = w->n_act;
  rg_qp_real s = sign_of(sgn), d = row_dot(w, i, i);
  rg_qp_real *z = w->tmp;
  const rg_qp_real *mi = &w->M[i * w->n];
  for (k = 0; k + 4 <= na; k += 4) { /* the Gram column, four active rows per pass over row i */
    const int *a = &w->act[k];
    int q, k0 = w->lead[a[0]];
    for (q = 1; q < 4; ++q) k0 = w->lead[a[q]] < k0 ? w->lead[a[q]] : k0;
    k0 = later(k0, w->lead[i]); /* M's rows are zero before their leads */
    dot4(&w->M[a[0] * w->n + k0], &w->M[a[1] * w->n + k0], &w->M[a[2] * w->n + k0], &w->M[a[3] * w->n + k0], &mi[k0],
         w->n - k0, &z[k]);
  }
  for (; k < na; ++k) z[k] = row_dot(w, w->act[k], i);
  for (k = 0; k < na; ++k) z[k] *= s * sign_of(w->sgn[k]);
  row_solve(z, w->F, na, 0);
  for (k = 0; k < na; ++k) { /* z becomes D^-1 F^-1 (the Gram column), F's new row */
    rg_qp_real f = z[k] * w->rD[k];
    d -= f * z[k];
    z[k] = f;
  }
  if (d <= QP_PIVOT || na >= w->n) {
    for (k = na - 1; k >= 0; --k)
      for (p = k + 1; p < na; ++p) z[k] -= w->F[p * N_ + k] * z[p];
    w->tmp2[0] = d > 0 ? d : 0;
    return 1;
  }
  for (k = 0; k < na; ++k) w->F[na * N_ + k] = z[k];
  w->D[na] = d;
  w->rD[na] = 1 / d;
  w->act[na] = i;
  w->sgn[na] = sgn;
  w->marg[na] = 0;
  w->lam[na] = 0;
  w->state[i] = ACTIVE;
  w->n_act = na + 1;
  return 0;
}

/* Remove active entry j: its row and column leave F D F', and the entries after it take a rank-one
 * update of their factor by d_j f f' (f: F's column j below j), O(k^2) and no Gram entry made again. */
static void remove_row(rg_qp_work *w, int j) {
  int i, k, na = w->n_act - 1;
  rg_qp_real *f = w->tmp2, alpha = w->D[j];
  w->state[w->act[j]] = 0;
  for (i = j; i < na; ++i) f[i] = w->F[(i + 1) * N_ + j];
  for (i = j; i < na; ++i) {
    w->act[i] = w->act[i + 1];
    w->sgn[i] = w->sgn[i + 1];
    w->marg[i] = w->marg[i + 1];
    w->lam[i] = w->lam[i + 1];
    w->D[i] = w->D[i + 1];
    w->rD[i] = w->rD[i + 1];
    for (k = 0; k < j; ++k) w->F[i * N_ + k] = w->F[(i + 1) * N_ + k];
    for (k = j; k < i; ++k) w->F[i * N_ + k] = w->F[(i + 1) * N_ + k + 1];
  }
  w->n_act = na;
  if (w->fw_ok > j) w->fw_ok = j;
  for (i = 0; i < w->m; ++i) /* a row held as a combination of active rows is looked at again */
    if (w->state[i] == REDUNDANT) w->state[i] = 0;
  for (k = j; k < na; ++k) { /* L D L' + alpha f f' (Gill, Golub, Murray and Saunders, method C1) */
    rg_qp_real p = f[k], d = w->D[k] + alpha * p * p, inv = 1 / d, b = p * alpha * inv;
    alpha = w->D[k] * alpha * inv;
    w->D[k] = d;
    w->rD[k] = inv;
    for (i = k + 1; i < na; ++i) {
      f[i] -= p * w->F[i * N_ + k];
      w->F[i * N_ + k] += b * f[i];
    }
  }
}

/* Row i (entering with sign s) depends on the active rows with coefficients c = w->tmp and no
 * inequality can make room: s m_i = sum c_k s_k m_k, so s a_i = sum c'_k s_k a_k with
 * c'_k = c_k |L^-1 a_i| / |L^-1 a_k|, in the raw rows, where no shift by a.H^-1 g can hide a digit.
 * It is a Farkas certificate of infeasibility when what the combination asks of row i is beyond its
 * raw bound by more than the rounding of the terms; the row holds (redundant) when within it; and
 * the problem is beyond the working precision when the row is only nearly dependent and an iterate
 * of a reasonable size could close the gap. */
static rg_qp_real raw_beta(const rg_qp_work *w, int r, signed char s) { return s < 0 ? -w->lo[r] : w->hi[r]; }

static int dependent_row(rg_qp_work *w, int i, signed char s) {
  int k;
  rg_qp_real b = raw_beta(w, i, s), gap = b, scale = QP_FABS(b), left = QP_SQRT(w->tmp2[0]);
  for (k = 0; k < w->n_act; ++k) {
    int r = w->act[k];
    rg_qp_real ck = w->tmp[k] * w->nrm[i] / w->nrm[r], bk = raw_beta(w, r, w->sgn[k]);
    gap -= ck * bk;
    scale += QP_FABS(ck * bk);
  }
  if (-gap <= QP_PRIMAL * 4 * scale) {
    w->state[i] = REDUNDANT;
    return RG_QP_OK;
  }
  if (left * (w->unorm + w->bscale[i] + scale / w->nrm[i]) * QP_FAR > -gap / w->nrm[i]) return RG_QP_NUMERICAL;
  return RG_QP_INFEASIBLE;
}

/* Add row i; if it depends on the active rows, move the multipliers along the dual's unbounded
 * direction until an inequality's multiplier reaches zero, drop that one and retry. A marginal row
 * (its miss within the rounding of the iterate, though beyond that of its own terms) that depends
 * on the active rows is held redundant instead: exchanging rows over a miss of rounding size is
 * what makes a degenerate vertex cycle. */
static int add_or_exchange(rg_qp_work *w, int i, signed char sgn, int marginal) {
  rg_qp_real t_new = 0;
  while (add_row(w, i, sgn)) {
    int k, j = -1;
    if (marginal) { /* missed by less than the rounding of the iterate, and dependent: it holds */
      w->state[i] = REDUNDANT;
      return RG_QP_OK;
    }
    rg_qp_real t = 0;
    for (k = 0; k < w->n_act; ++k) {
      if (!is_eq(w, w->act[k]) && w->tmp[k] > QP_DUAL) {
        rg_qp_real r = w->lam[k] / w->tmp[k];
        if (j < 0 || r < t) t = r, j = k;
      }
    }
    if (j < 0) return dependent_row(w, i, sgn);
    if (t <= 0 && w->swaps[i]++ > 0) { /* its second exchange that moves nothing: a degenerate vertex */
      w->state[i] = SETTLED;              /* cycles on rounding; it is held to its bound in x-space */
      return RG_QP_OK;
    }
    for (k = 0; k < w->n_act; ++k) w->lam[k] -= t * w->tmp[k];
    t_new += t;
    remove_row(w, j);
  }
  w->lam[w->n_act - 1] = t_new; /* the new row enters with the multiplier it gained */
  return RG_QP_OK;
}

/* y = L'^-1 b (L's rows read in order). */
static void back_solve(const rg_qp_work *w, const rg_qp_real *b, rg_qp_real *y) {
  int i, n = w->n;
  for (i = 0; i < n; ++i) y[i] = b[i];
  column_solve(y, w->L, n, w->rd);
}

/* Make row i of M when a solve first needs it: (L^-1 a_i)' normalised, its bounds and scale in the
 * same units. A row that is not zero stays a row however small its image (no row is dropped); one
 * whose image underflows to zero or overflows is beyond the working precision. */
static int finish_row(rg_qp_work *w, int i) {
  rg_qp_real *mi = &w->M[i * w->n], nrm, inv, mv, b = 0, zterms;
  int j, n = w->n, first = w->lead[i];
  mv = row_terms(&w->A[i * n + first], &w->z[first], n - first, &w->asum[i], &zterms);
  if (!qp_finite(w->asum[i]) || !qp_finite(mv)) return RG_QP_NOT_FINITE;
  w->dlo[i] = w->lo[i] + mv;
  w->dhi[i] = w->hi[i] + mv;
  if (w->bnd[i] & HAS_LO) b = QP_FABS(w->lo[i]);
  if (w->bnd[i] & HAS_HI) b = qp_max(b, QP_FABS(w->hi[i]));
  w->bscale[i] = b + zterms;
  nrm = QP_SQRT(row_dot(w, i, i));
  if (!(nrm > 0) || !qp_finite(nrm)) return RG_QP_NUMERICAL;
  inv = 1 / nrm;
  for (j = first; j < n; ++j) mi[j] *= inv;
  w->nrm[i] = nrm;
  w->dlo[i] = w->bnd[i] & HAS_LO ? w->dlo[i] * inv : -INFINITY; /* an absent bound cannot be missed: */
  w->dhi[i] = w->bnd[i] & HAS_HI ? w->dhi[i] * inv : INFINITY;   /* the test needs no branch on it */
  w->bscale[i] *= inv;
  w->made[i] = 1;
  w->n_unmade -= 1;
  return RG_QP_OK;
}

static int build_row(rg_qp_work *w, int i) {
  rg_qp_real *mi = &w->M[i * w->n];
  const rg_qp_real *ai = &w->A[i * w->n];
  int j, n = w->n, first = w->lead[i];
  if (w->made[i]) return RG_QP_OK;
  for (j = 0; j < first; ++j) mi[j] = 0;
  for (j = first; j < n; ++j) mi[j] = ai[j];
  row_solve(&mi[first], &w->L[first * N_ + first], n - first, &w->rd[first]);
  return finish_row(w, i);
}

/* make_row for count rows at once (rows is reordered): rows of one lead, four at a time, share
 * each row of L they read; the others are made one by one. */
static int build_rows(rg_qp_work *w, int *rows, int count) {
  int b, j, r, n = w->n, status;
  for (b = 1; b < count; ++b) { /* by lead (insertion: the lists are short) */
    int t = rows[b], k = b;
    for (; k > 0 && w->lead[rows[k - 1]] > w->lead[t]; --k) rows[k] = rows[k - 1];
    rows[k] = t;
  }
  for (b = 0; b + 4 <= count; b += 4) {
    const int *t = &rows[b];
    rg_qp_real *m[4], sums[4];
    int f = w->lead[t[0]];
    if (w->lead[t[3]] != f) { /* not one lead: the first alone, then the next four */
      if ((status = build_row(w, t[0])) != RG_QP_OK) return status;
      b -= 3;
      continue;
    }
    for (r = 0; r < 4; ++r) {
      m[r] = &w->M[t[r] * w->n];
      for (j = 0; j < f; ++j) m[r][j] = 0;
    }
    for (j = f; j < n; ++j) {
      dot4(&m[0][f], &m[1][f], &m[2][f], &m[3][f], &w->L[j * N_ + f], j - f, sums);
      for (r = 0; r < 4; ++r) m[r][j] = (w->A[t[r] * n + j] - sums[r]) * w->rd[j];
    }
    for (r = 0; r < 4; ++r)
      if ((status = finish_row(w, t[r])) != RG_QP_OK) return status;
  }
  for (; b < count; ++b)
    if ((status = build_row(w, rows[b])) != RG_QP_OK) return status;
  return RG_QP_OK;
}

/* make_row and make_rows, timed as the part that makes rows */
static int make_row(rg_qp_work *w, int i) {
  int was = w->part, status;
  if (w->made[i]) return RG_QP_OK;
  qp_part(w, RG_QP_PART_ROWS);
  status = build_row(w, i);
  qp_part(w, was);
  return status;
}

static int make_rows(rg_qp_work *w, int *rows, int count) {
  int was = w->part, status;
  if (count == 0) return RG_QP_OK;
  qp_part(w, RG_QP_PART_ROWS);
  status = build_rows(w, rows, count);
  qp_part(w, was);
  return status;
}

/* H = LL' (n x n row-major, lower triangle read, plus eps on the diagonal), row by row, four entries
 * of a row per pass over it. NOT_CONVEX when a pivot falls to QP_CHOL of its diagonal entry; *ratio
 * receives the smallest pivot over its diagonal entry. */
static int factor(rg_qp_work *w, const rg_qp_real *H, int n, rg_qp_real eps, rg_qp_real *ratio) {
  int i, j;
  *ratio = 1;
  for (i = 0; i < n; ++i) {
    rg_qp_real *li = &w->L[i * N_], d, hii = H[i * n + i] + eps;
    for (j = 0; j + 3 < i; j += 4) {
      const rg_qp_real *l0 = &w->L[j * N_], *l1 = l0 + N_, *l2 = l1 + N_, *l3 = l2 + N_;
      rg_qp_real s0 = H[i * n + j], s1 = H[i * n + j + 1], s2 = H[i * n + j + 2], s3 = H[i * n + j + 3];
      int k;
      for (k = 0; k < j; ++k) {
        rg_qp_real x = li[k];
        s0 -= x * l0[k];
        s1 -= x * l1[k];
        s2 -= x * l2[k];
        s3 -= x * l3[k];
      }
      li[j] = s0 * w->rd[j];
      s1 -= li[j] * l1[j];
      s2 -= li[j] * l2[j];
      s3 -= li[j] * l3[j];
      li[j + 1] = s1 * w->rd[j + 1];
      s2 -= li[j + 1] * l2[j + 1];
      s3 -= li[j + 1] * l3[j + 1];
      li[j + 2] = s2 * w->rd[j + 2];
      s3 -= li[j + 2] * l3[j + 2];
      li[j + 3] = s3 * w->rd[j + 3];
    }
    for (; j < i; ++j) li[j] = (H[i * n + j] - dot(li, &w->L[j * N_], j)) * w->rd[j];
    d = hii - dot(li, li, i);
    if (!qp_finite(d)) return RG_QP_NOT_FINITE; /* a NaN or an infinity in H's row i (or an overflow) */
    if (!(hii > 0) || !(d > QP_CHOL * hii)) return RG_QP_NOT_CONVEX;
    if (d < *ratio * hii) *ratio = d / hii;
    li[i] = QP_SQRT(d);
    w->rd[i] = 1 / li[i]; /* divisions by the pivots become products (a division is ~14 cycles on a small core) */
  }
  return RG_QP_OK;
}

/* v = L^-1 g and z = L'^-1 v (so that a_i . z = (L^-1 a_i) . v), and each row's bounds shifted by
 * it; the rows of M are made only when needed (make_row). Whether a bound is present is decided on
 * the raw lo and hi, before any shift. */
static int setup(rg_qp_work *w, const rg_qp_real *g, const rg_qp_real *A, const rg_qp_real *lo, const rg_qp_real *hi) {
  int i, n = w->n;
  for (i = 0; i < n; ++i) w->v[i] = g[i];
  row_solve(w->v, w->L, n, w->rd);
  back_solve(w, w->v, w->z);
  w->A = A;
  w->lo = lo;
  w->hi = hi;
  w->n_unmade = 0;
  for (i = 0; i < w->m; ++i) {
    int first = lead_of(&A[i * n], n);
    w->lead[i] = first;
    w->made[i] = 0;
    w->state[i] = 0;
    w->swaps[i] = 0;
    w->again[i] = 0;
    w->bnd[i] = (signed char)((lo[i] > -RG_QP_INF ? HAS_LO : 0) | (hi[i] < RG_QP_INF ? HAS_HI : 0));
    if (lo[i] == hi[i]) w->bnd[i] |= IS_EQ;
    if (w->bnd[i] == 0) { /* no bound: nothing can miss it (its entries must still be numbers) */
      if (!all_finite(&A[i * n + first], n - first)) return RG_QP_NOT_FINITE;
      w->state[i] = ZERO;
      continue;
    }
    if (first == n) { /* a zero row holds when 0 is within its bounds, and nothing can satisfy it else */
      if ((w->bnd[i] & HAS_LO && lo[i] > 0) || (w->bnd[i] & HAS_HI && hi[i] < 0)) return RG_QP_INFEASIBLE;
      w->state[i] = ZERO;
      continue;
    }
    w->n_unmade += 1; /* its shift, norm and scale when it is made (finish_row) */
  }
  return RG_QP_OK;
}

static int cold_start(rg_qp_work *w) {
  int i, status;
  w->n_act = 0;
  w->fw_ok = 0;
  for (i = 0; i < w->m; ++i) {
    if (w->state[i] != 0 || !is_eq(w, i)) continue;
    status = make_row(w, i);
    if (status != RG_QP_OK) return status;
    (void)add_row(w, i, 1); /* one that depends on those before is decided when found violated */
  }
  return RG_QP_OK;
}

/* The previous active set, kept where its rows still apply; then the inequalities whose multipliers
 * are negative on the kept set are dropped (the most negative first) until the set is dual
 * feasible. Returns the number of entries kept. */
static int warm_start(rg_qp_work *w, const int *prev_act, const signed char *prev_sgn, int prev_n, int *status) {
  int k, nk = 0;
  *status = RG_QP_OK;
  w->n_act = 0;
  w->fw_ok = 0;
  for (k = 0; k < prev_n; ++k) { /* the rows that still apply, made together */
    int r = prev_act[k];
    signed char s = prev_sgn[k];
    if (r < 0 || r >= w->m || w->state[r] != 0 || w->made[r]) continue;
    if (!is_eq(w, r) && !(w->bnd[r] & (s < 0 ? HAS_LO : HAS_HI))) continue;
    w->todo[nk++] = r;
  }
  *status = make_rows(w, w->todo, nk);
  if (*status != RG_QP_OK) return 0;
  for (k = 0; k < prev_n; ++k) {
    int r = prev_act[k];
    if (r >= 0 && r < w->m && w->state[r] == 0 && w->made[r]) (void)add_row(w, r, prev_sgn[k]);
  }
  for (;;) {
    int j = -1;
    rg_qp_real worst = 0, top = 0;
    active_multipliers(w);
    for (k = 0; k < w->n_act; ++k) top = qp_max(top, QP_FABS(w->lam_star[k]));
    for (k = 0; k < w->n_act; ++k)
      if (!is_eq(w, w->act[k]) && w->lam_star[k] < -QP_DUAL * top && w->lam_star[k] < worst)
        worst = w->lam_star[k], j = k;
    if (j < 0) break;
    remove_row(w, j);
  }
  for (k = 0; k < w->n_act; ++k) w->lam[k] = w->lam_star[k];
  return w->n_act;
}

/* x = L'^-1 u - z, then refined in x-space on the active rows: the least change of x in H's metric
 * that puts each active row on its raw bound, repeated (at most three times) while a row misses its
 * bound by more than the rounding of its terms and each pass at least halves the largest miss.
 * Returns the number of passes that moved x. */
static int primal(rg_qp_work *w, rg_qp_real *x) {
  int i, k, pass, n = w->n;
  rg_qp_real before = 0;
  for (i = 0; i < n; ++i) x[i] = w->y[i] - w->z[i];
  for (pass = 0; pass < 3 && w->n_act > 0; ++pass) {
    rg_qp_real xmax = 0, worst = 0;
    for (i = 0; i < n; ++i) xmax = qp_max(xmax, QP_FABS(x[i]));
    for (k = 0; k < w->n_act; ++k) {
      int r = w->act[k];
      const rg_qp_real *ar = &w->A[r * n];
      rg_qp_real b = w->sgn[k] < 0 ? w->lo[r] : w->hi[r], res = b - dot(&ar[w->lead[r]], &x[w->lead[r]], n - w->lead[r]);
      rg_qp_real scale = w->asum[r] * xmax + QP_FABS(b);
      if (QP_FABS(res) > worst * scale) worst = scale > 0 ? QP_FABS(res) / scale : worst;
      w->lam_star[k] = sign_of(w->sgn[k]) * res / w->nrm[r];
    }
    if (worst <= 8 * QP_EPS || (pass > 0 && worst > before / 2)) return pass;
    before = worst;
    gram_solve(w, w->lam_star);
    for (i = 0; i < n; ++i) w->u[i] = 0;
    for (k = 0; k < w->n_act; ++k) {
      const rg_qp_real *mr = &w->M[w->act[k] * w->n];
      rg_qp_real c = w->lam_star[k] * sign_of(w->sgn[k]);
      int k0 = w->lead[w->act[k]];
      axpy(&w->u[k0], c, &mr[k0], n - k0);
    }
    back_solve(w, w->u, w->tmp);
    for (i = 0; i < n; ++i) x[i] += w->tmp[i];
  }
  return pass;
}

/* The answer's check in x-space, on every row with its raw bounds, where no shift by a.H^-1 g can
 * hide a digit; a row's scale is |a_i|_1 |x|_inf plus its bound's magnitude (tested: x is the
 * iterate at which the rows not made were just tested on their raw bounds, so only the made ones are
 * looked at again). Returns RG_QP_OK when every row meets its bounds within QP_CHECK of its scale and no
 * row the solve may still add (any not active) misses by more than QP_PRIMAL; else the most missed such
 * row in *worst (its side in *side) and RG_QP_MAX_ITER for the solve to go on, or NUMERICAL when
 * the miss is on a row the solve cannot add. */
static int check(const rg_qp_work *w, const rg_qp_real *x, int tested, int *worst, signed char *side) {
  int i, n = w->n, status = RG_QP_OK;
  rg_qp_real most = 0, xmax = 0;
  *worst = -1;
  for (i = 0; i < n; ++i) {
    if (!qp_finite(x[i])) return RG_QP_NOT_FINITE;
    xmax = qp_max(xmax, QP_FABS(x[i]));
  }
  for (i = 0; i < w->m; ++i) {
    const rg_qp_real *ai = &w->A[i * n];
    rg_qp_real ax, scale, over, under, asum, terms;
    if (w->state[i] == ZERO) continue;
    if (w->made[i]) {
      ax = dot(&ai[w->lead[i]], &x[w->lead[i]], n - w->lead[i]);
      asum = w->asum[i];
    } else if (tested) { /* x is the iterate its raw bounds were just tested at */
      continue;
    } else {
      ax = row_terms(&ai[w->lead[i]], &x[w->lead[i]], n - w->lead[i], &asum, &terms);
    }
    scale = asum * xmax + qp_max(w->bnd[i] & HAS_LO ? QP_FABS(w->lo[i]) : 0,
                                       w->bnd[i] & HAS_HI ? QP_FABS(w->hi[i]) : 0);
    over = w->bnd[i] & HAS_HI ? (ax - w->hi[i]) / scale : 0;
    under = w->bnd[i] & HAS_LO ? (w->lo[i] - ax) / scale : 0;
    if (w->state[i] != ACTIVE && (w->state[i] != SETTLED || w->again[i] == 0) &&
        (over > QP_PRIMAL || under > QP_PRIMAL)) { /* a settled row is taken back once */
      if (over > most) most = over, *worst = i, *side = 1;
      if (under > most) most = under, *worst = i, *side = -1;
    } else if (over > QP_CHECK || under > QP_CHECK) {
      status = RG_QP_NUMERICAL;
    }
  }
  return *worst >= 0 ? RG_QP_MAX_ITER : status;
}

unsigned long rg_qp_work_size(void) { return (unsigned long)sizeof(rg_qp_work); }
int rg_qp_iterations(const rg_qp_work *w) { return w->iterations; }
int rg_qp_warm_used(const rg_qp_work *w) { return w->warm_used; }

void rg_qp_reset(rg_qp_work *w) {
  w->n_act = 0;
  w->fw_ok = 0;
  w->n_act_orig = 0;
  w->iterations = 0;
  w->warm_used = 0;
}

void rg_qp_set_proximal(rg_qp_work *w, rg_qp_real eps, int max_outer) {
  w->prox = eps > 0 && qp_finite(eps) ? eps : 0;
  w->prox_max = max_outer > 0 ? max_outer : 1000;
}

/* The dual active-set solve on contiguous data (n x n, m x n) whose H is factored in w->L, from the
 * given warm active set. */
static int solve_core(rg_qp_work *w, const rg_qp_real *g, const rg_qp_real *A, const rg_qp_real *lo,
                      const rg_qp_real *hi, const int *prev_act, const signed char *prev_sgn, int prev_n, int max_iter,
                      rg_qp_real *x) {
  int i, k, it, status, n = w->n, m = w->m, hidden = 0;
  w->n_act = 0;
  w->fw_ok = 0;
  status = setup(w, g, A, lo, hi);
  if (status != RG_QP_OK) return status;
  qp_part(w, RG_QP_PART_START);
  if (max_iter <= 0) max_iter = 4 * (n + m);
  w->lazy_its = 0;
  status = RG_QP_OK;
  if (prev_n > 0) w->warm_used = warm_start(w, prev_act, prev_sgn, prev_n, &status);
  if (status == RG_QP_OK && w->warm_used == 0) status = cold_start(w);
  if (status != RG_QP_OK) return status;
  qp_part(w, RG_QP_PART_ITER);

  for (it = 0; it < max_iter; ++it) {
    int j = -1, worst = -1, marginal = 0, found = 0, fresh, nb, nn, nu, b, moved;
    rg_qp_real alpha = 1, viol = 0, top = 0, uterms;
    signed char wsgn = 0;
    w->iterations += 1;
    if (it > 0 || w->warm_used == 0) active_multipliers(w); /* a warm start leaves them made */
    for (k = 0; k < w->n_act; ++k) top = qp_max(top, QP_FABS(w->lam_star[k]));
    for (k = 0; k < w->n_act; ++k) {
      if (!is_eq(w, w->act[k]) && w->lam_star[k] < -QP_DUAL * top) {
        rg_qp_real a = w->lam[k] / (w->lam[k] - w->lam_star[k]);
        if (j < 0 || a < alpha) alpha = a, j = k;
      }
    }
    if (j >= 0) { /* step towards lam* until a multiplier reaches zero; drop it */
      int r = w->act[j], settle = w->marg[j];
      for (k = 0; k < w->n_act; ++k) w->lam[k] += alpha * (w->lam_star[k] - w->lam[k]);
      remove_row(w, j);
      if (settle) w->state[r] = SETTLED; /* else it would enter and leave again on the same rounding */
      continue;
    }
    for (k = 0; k < w->n_act; ++k) w->lam[k] = is_eq(w, w->act[k]) || w->lam_star[k] > 0 ? w->lam_star[k] : 0;
    for (i = 0; i < n; ++i) w->u[i] = 0;
    uterms = 0;
    for (k = 0; k + 4 <= w->n_act; k += 4) { /* four active rows per pass over u, from their first lead */
      const rg_qp_real *rows[4];
      rg_qp_real c[4];
      int q, k0 = n;
      for (q = 0; q < 4; ++q) {
        int r = w->act[k + q];
        c[q] = -w->lam[k + q] * sign_of(w->sgn[k + q]);
        uterms += QP_FABS(c[q]);
        k0 = w->lead[r] < k0 ? w->lead[r] : k0;
      }
      for (q = 0; q < 4; ++q) rows[q] = &w->M[w->act[k + q] * w->n + k0];
      axpy4(&w->u[k0], c, rows, n - k0);
    }
    for (; k < w->n_act; ++k) {
      const rg_qp_real *mr = &w->M[w->act[k] * w->n];
      rg_qp_real c = w->lam[k] * sign_of(w->sgn[k]);
      int k0 = w->lead[w->act[k]];
      axpy(&w->u[k0], -c, &mr[k0], n - k0);
      uterms += QP_FABS(c);
    }
    w->unorm = QP_SQRT(dot(w->u, w->u, n));
    /* testing rows not made costs each iteration a solve with L' (about what making one row costs):
     * once such iterations outnumber the rows left, all are made (rent or buy: at most twice the
     * cheaper of the two, whatever the number of iterations to come) */
    if (w->n_unmade > 0 && ++w->lazy_its >= w->n_unmade) {
      int nk = 0;
      for (i = 0; i < m; ++i)
        if (w->state[i] == 0 && !w->made[i]) w->todo[nk++] = i;
      status = make_rows(w, w->todo, nk);
      if (status != RG_QP_OK) return status;
    }
    fresh = w->n_unmade > 0; /* y only to test rows not yet made (a made row is tested with u) */
    if (fresh) { /* a row's product with u is a_i . y over its norm: a row not made is missed when
                  * a_i . (y - z), the iterate in x, is beyond its raw bound */
      back_solve(w, w->u, w->y);
      for (i = 0; i < n; ++i) w->xt[i] = w->y[i] - w->z[i];
    }
    nb = 0;
    nu = 0;
    for (i = 0; i < m; ++i) { /* the rows not active to test, made or not (listed without a branch) */
      int idle = w->state[i] == 0, made = w->made[i] != 0;
      w->todo[nb] = i, nb += idle & made;
      w->fresh_rows[nu] = i, nu += idle & !made;
    }
    nn = 0;
    for (b = 0; b < nu; ++b) { /* a row not made: its raw violation has the sign of the scaled one, and it
                                * is made only if positive */
      int k0, r0 = w->fresh_rows[b];
      rg_qp_real r;
      i = r0;
      k0 = w->lead[i];
      r = dot(&A[i * n + k0], &w->xt[k0], n - k0);
      if (!qp_finite(r)) return RG_QP_NOT_FINITE; /* a NaN or an infinity in the row */
      if ((w->bnd[i] & HAS_HI && r > w->hi[i]) || (w->bnd[i] & HAS_LO && r < w->lo[i])) w->fresh_rows[nn++] = r0;
    }
    status = make_rows(w, w->fresh_rows, nn); /* the rows found violated, made together */
    if (status != RG_QP_OK) return status;
    for (k = 0; k < nn; ++k) w->todo[nb++] = w->fresh_rows[k];
    for (b = 0; b + 4 <= nb; b += 4) {
      const int *t = &w->todo[b];
      int k0 = w->lead[t[0]];
      for (k = 1; k < 4; ++k) k0 = w->lead[t[k]] < k0 ? w->lead[t[k]] : k0; /* M is zero before each lead */
      dot4(&w->M[t[0] * w->n + k0], &w->M[t[1] * w->n + k0], &w->M[t[2] * w->n + k0], &w->M[t[3] * w->n + k0], &w->u[k0],
           n - k0, &w->mu[b]);
    }
    for (; b < nb; ++b) w->mu[b] = row_vec(w, w->todo[b], w->u);
    for (b = 0; b < nb; ++b) { /* the most violated row not active, relative to its scale */
      rg_qp_real mu = w->mu[b], tol, over, under;
      int close;
      i = w->todo[b];
      over = mu - w->dhi[i];
      under = w->dlo[i] - mu;
      if (qp_max(over, under) <= 0) continue;
      /* a bound on the rounding of m.u - bound: of the iterate's size, and of the terms of u (unit rows
       * times the multipliers, which may cancel to far below them) */
      tol = QP_PRIMAL * (w->unorm + w->bscale[i]) + 16 * QP_EPS * uterms;
      close = over <= tol && under <= tol;
      if (close) { /* too close to tell by it: the rounding of this row's own terms */
        int k0 = w->lead[i];
        tol = QP_PRIMAL * (abs_dot(&w->M[i * w->n + k0], &w->u[k0], n - k0) + w->bscale[i]);
      }
      over -= tol;
      under -= tol;
      if (over > viol) viol = over, worst = i, wsgn = 1, marginal = close;
      if (under > viol) viol = under, worst = i, wsgn = -1, marginal = close;
    }
    if (worst < 0) { /* optimal in u: x = L'^-1 (u - v) = y - z, refined on the active rows, checked in x */
      if (!fresh) back_solve(w, w->u, w->y);
      qp_part(w, RG_QP_PART_FINISH);
      moved = primal(w, x);
      status = check(w, x, fresh && !moved, &worst, &wsgn);
      if (status != RG_QP_MAX_ITER) return status;
      qp_part(w, RG_QP_PART_ITER);
      w->state[worst] = 0; /* a row whose miss the shift hid in u, or held on a rounding: it enters as any
                            * and is settled if it leaves (its miss is below what u can see) */
      hidden += 1;
      found = 1;
      w->again[worst] += 1;
      status = make_row(w, worst);
      if (status != RG_QP_OK) return status;
    }
    status = add_or_exchange(w, worst, wsgn, marginal);
    if (status != RG_QP_OK) return status;
    if (w->state[worst] == ACTIVE) w->marg[w->n_act - 1] = (signed char)(marginal || found);
  }
  /* out of iterations: when x kept finding misses that u could not see, the shift by a.H^-1 g has
   * swallowed the digits the iterations need (a far-off unconstrained minimum): beyond the working
   * precision, not a matter of more iterations */
  return hidden > 1 ? RG_QP_NUMERICAL : RG_QP_MAX_ITER;
}

/* The reduced problem, factored once: plainly, or (when the proximal option is on and H is singular
 * or ill-conditioned) as a sequence of problems with H + eps I and g - eps x_k, each warm-started
 * from the last, until x stops moving. */
static int solve_reduced(rg_qp_work *w, const rg_qp_real *H, const rg_qp_real *g, const rg_qp_real *A,
                         const rg_qp_real *lo, const rg_qp_real *hi, int *prev_act, signed char *prev_sgn, int prev_n,
                         int max_iter, rg_qp_real *x) {
  int i, k, outer, status, n = w->n;
  rg_qp_real ratio, hmax = 0, gmax = 0, eps, scale = 0;
  status = factor(w, H, n, 0, &ratio);
  if (w->prox == 0 || (status == RG_QP_OK && ratio > QP_ILL))
    return status == RG_QP_OK ? solve_core(w, g, A, lo, hi, prev_act, prev_sgn, prev_n, max_iter, x) : status;
  for (i = 0; i < n; ++i) hmax = qp_max(hmax, QP_FABS(H[i * n + i])), gmax = qp_max(gmax, QP_FABS(g[i]));
  eps = w->prox * (hmax > 0 ? hmax : 1);
  status = factor(w, H, n, eps, &ratio);
  if (status != RG_QP_OK) return status;
  for (i = 0; i < n; ++i) x[i] = 0;
  w->prox_iterations = 0;
  for (outer = 0; outer < w->prox_max; ++outer) {
    rg_qp_real move = 0;
    for (i = 0; i < n; ++i) w->gp[i] = g[i] - eps * x[i];
    for (i = 0; i < n; ++i) w->xp[i] = x[i];
    status = solve_core(w, w->gp, A, lo, hi, prev_act, prev_sgn, prev_n, max_iter, x);
    w->prox_iterations = outer + 1;
    if (status != RG_QP_OK) return status;
    for (k = 0; k < w->n_act; ++k) prev_act[k] = w->act[k], prev_sgn[k] = w->sgn[k];
    prev_n = w->n_act;
    for (i = 0; i < n; ++i) {
      move = qp_max(move, QP_FABS(x[i] - w->xp[i]));
      scale = qp_max(scale, QP_FABS(x[i]));
    }
    if (eps * move <= QP_PROX * (hmax * scale + gmax)) return RG_QP_OK; /* scale: the largest |x| seen */
  }
  return RG_QP_MAX_ITER;
}

/* 1 if x meets every row of the problem as given within QP_CHECK of |a_i|_1 |x|_inf + |bound|: the
 * check of an answer found with fixed variables eliminated, on the rows before elimination. */
static int holds(int n, int m, const rg_qp_real *A, const rg_qp_real *lo, const rg_qp_real *hi, const rg_qp_real *x) {
  int i, k;
  rg_qp_real xmax = 0;
  for (k = 0; k < n; ++k) xmax = qp_max(xmax, QP_FABS(x[k]));
  for (i = 0; i < m; ++i) {
    const rg_qp_real *ai = &A[i * n];
    rg_qp_real ax = dot(ai, x, n), b = 0, tol;
    int has_lo = lo[i] > -RG_QP_INF, has_hi = hi[i] < RG_QP_INF;
    if (has_lo) b = QP_FABS(lo[i]);
    if (has_hi) b = qp_max(b, QP_FABS(hi[i]));
    tol = QP_CHECK * (abs_sum(ai, n) * xmax + b);
    if ((has_lo && lo[i] - ax > tol) || (has_hi && ax - hi[i] > tol)) return 0;
  }
  return 1;
}

/* H(i, j) from the lower triangle of the n x n row-major H. */
static rg_qp_real lower(const rg_qp_real *H, int n, int i, int j) { return i >= j ? H[i * n + j] : H[j * n + i]; }

/* g finite and no bound NaN; the bounds ordered. H and A are checked where they are read (a
 * non-finite entry makes the Cholesky factor, a row's norm or a shift non-finite), and the entries
 * no solve reads (between fixed variables) apart. */
static int check_data(int n, int m, const rg_qp_real *g, const rg_qp_real *lo, const rg_qp_real *hi) {
  int i;
  if (!all_finite(g, n)) return RG_QP_NOT_FINITE;
  for (i = 0; i < m; ++i)
    if (lo[i] != lo[i] || hi[i] != hi[i]) return RG_QP_NOT_FINITE;
  for (i = 0; i < m; ++i) /* a lower bound at +inf (or an upper one at -inf) is present and cannot hold */
    if (lo[i] > hi[i] || lo[i] >= RG_QP_INF || hi[i] <= -RG_QP_INF) return RG_QP_INFEASIBLE;
  return RG_QP_OK;
}

static int solve(rg_qp_work *w, int n, int m, const rg_qp_real *H, const rg_qp_real *g, const rg_qp_real *A,
                 const rg_qp_real *lo, const rg_qp_real *hi, int warm, int max_iter, rg_qp_real *x) {
  int i, j, k, a, nf = 0, nfix = 0, mr = 0, prev_n = 0, status, big_shift = 0;
  int prev_act[N_];
  signed char prev_sgn[N_];
  rg_qp_real ratio;
  if (n < 1 || n > RG_QP_MAX_N || m < 0 || m > RG_QP_MAX_M) return RG_QP_BAD_SIZE;
  w->iterations = 0;
  w->warm_used = 0;
  w->prox_iterations = 0;
  if (warm && w->n_orig == n && w->m_orig == m) prev_n = w->n_act_orig;
  w->n_act_orig = 0;
  status = check_data(n, m, g, lo, hi);
  if (status != RG_QP_OK) return status;
  for (j = 0; j < n; ++j) w->fixed[j] = 0;
  for (i = 0; i < m; ++i) { /* a row with one non-zero and equal finite bounds fixes its variable */
    int nz = 0, col = -1;
    w->red_row[i] = 0;
    if (lo[i] == hi[i] && lo[i] > -RG_QP_INF && hi[i] < RG_QP_INF) {
      for (j = 0; j < n && nz < 2; ++j)
        if (A[i * n + j] != 0) ++nz, col = j;
    }
    if (nz == 1 && !w->fixed[col]) {
      w->fixed[col] = 1;
      w->xfix[col] = lo[i] / A[i * n + col];
      if (!qp_finite(w->xfix[col]) || !qp_finite(A[i * n + col])) return RG_QP_NOT_FINITE;
      w->red_row[i] = -1;
    }
  }
  for (j = 0; j < n; ++j) {
    if (!w->fixed[j]) w->free_idx[nf++] = j;
    else w->fixed_idx[nfix++] = j;
  }
  for (i = 0; i < m; ++i)
    if (w->red_row[i] == 0) w->red_row[i] = mr, w->orig_row[mr++] = i;
  w->n_orig = n;
  w->m_orig = m;
  for (a = 0; a < nfix; ++a) /* H between fixed variables, which no solve reads */
    for (k = 0; k <= a; ++k)
      if (!qp_finite(H[w->fixed_idx[a] * n + w->fixed_idx[k]])) return RG_QP_NOT_FINITE;
  for (a = 0; a < nf && nfix > 0; ++a) { /* the free variables' problem, the fixed ones' terms moved to g and the bounds */
    int fa = w->free_idx[a];
    rg_qp_real s = g[fa];
    for (j = 0; j < nfix; ++j) s += lower(H, n, fa, w->fixed_idx[j]) * w->xfix[w->fixed_idx[j]];
    if (!qp_finite(s)) return RG_QP_NOT_FINITE; /* H between a free and a fixed variable */
    w->gr[a] = s;
    for (k = 0; k <= a; ++k) w->Hr[a * nf + k] = H[fa * n + w->free_idx[k]]; /* fa >= free_idx[k]: lower */
  }
  for (k = 0; k < mr && nfix > 0; ++k) {
    int r = w->orig_row[k];
    rg_qp_real shift = 0;
    for (j = 0; j < nfix; ++j) shift += A[r * n + w->fixed_idx[j]] * w->xfix[w->fixed_idx[j]];
    if (!qp_finite(shift)) return RG_QP_NOT_FINITE;
    for (a = 0; a < nf; ++a) w->Ar[k * nf + a] = A[r * n + w->free_idx[a]];
    w->lor[k] = lo[r] <= -RG_QP_INF ? lo[r] : lo[r] - shift;
    w->hir[k] = hi[r] >= RG_QP_INF ? hi[r] : hi[r] - shift;
    if (QP_FABS(shift) > QP_FAR * qp_max(lo[r] > -RG_QP_INF ? QP_FABS(lo[r]) : 0, hi[r] < RG_QP_INF ? QP_FABS(hi[r]) : 0))
      big_shift = 1; /* the fixed terms dwarf the bounds: the answer is checked on the rows as given */
  }
  if (nf == 0) { /* everything fixed: H must still be positive definite, and the other rows hold */
    w->n = n;
    w->m = 0;
    status = w->prox > 0 ? RG_QP_OK : factor(w, H, n, 0, &ratio); /* semidefinite allowed with the proximal option */
    if (status != RG_QP_OK) return status;
    for (i = 0; i < n; ++i)
      if (!all_finite(&H[i * n], i + 1)) return RG_QP_NOT_FINITE;
    if (!holds(n, m, A, lo, hi, w->xfix)) return RG_QP_INFEASIBLE; /* the rows as given, as any answer's */
    for (j = 0; j < n; ++j) x[j] = w->xfix[j];
    return RG_QP_OK;
  }
  {
    int kept = 0; /* the previous active set, in this problem's row numbering */
    for (k = 0; k < prev_n; ++k) {
      int r = w->red_row[w->act_orig[k]];
      if (r >= 0) prev_act[kept] = r, prev_sgn[kept] = w->sgn_orig[k], ++kept;
    }
    prev_n = kept;
  }
  w->n = nf;
  w->m = nfix == 0 ? m : mr;
  if (nfix == 0) { /* nothing fixed: the problem as given (and every row kept) */
    status = solve_reduced(w, H, g, A, lo, hi, prev_act, prev_sgn, prev_n, max_iter, w->xr);
  } else {
    status = solve_reduced(w, w->Hr, w->gr, w->Ar, w->lor, w->hir, prev_act, prev_sgn, prev_n, max_iter, w->xr);
  }
  if (status != RG_QP_OK) return status;
  for (k = 0; k < w->n_act; ++k) w->act_orig[k] = w->orig_row[w->act[k]], w->sgn_orig[k] = w->sgn[k];
  w->n_act_orig = w->n_act;
  if (nfix == 0) {
    for (j = 0; j < n; ++j) x[j] = w->xr[j];
    return RG_QP_OK;
  }
  for (a = 0; a < nf; ++a) w->xo[w->free_idx[a]] = w->xr[a];
  for (j = 0; j < nfix; ++j) w->xo[w->fixed_idx[j]] = w->xfix[w->fixed_idx[j]];
  if (big_shift && !holds(n, m, A, lo, hi, w->xo)) { /* the fixed terms swallowed the free part's digits */
    w->n_act_orig = 0;
    return RG_QP_NUMERICAL;
  }
  for (j = 0; j < n; ++j) x[j] = w->xo[j];
  return RG_QP_OK;
}

int rg_qp_solve(rg_qp_work *w, int n, int m, const rg_qp_real *H, const rg_qp_real *g, const rg_qp_real *A,
                const rg_qp_real *lo, const rg_qp_real *hi, int warm, int max_iter, rg_qp_real *x) {
  int k, status;
  for (k = 0; k < RG_QP_N_PARTS; ++k) w->part_cycles[k] = 0;
  w->part = RG_QP_PART_SETUP;
  w->mark = QP_NOW();
  status = solve(w, n, m, H, g, A, lo, hi, warm, max_iter, x);
  qp_part(w, RG_QP_PART_SETUP); /* the part under way ends */
  return status;
}

int rg_qp_part_cycles(const rg_qp_work *w, int part) {
  return part >= 0 && part < RG_QP_N_PARTS ? (int)w->part_cycles[part] : 0;
}
