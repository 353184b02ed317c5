/* rg_qp.c: dense dual active-set QP solver (see rg_qp.h). */
#include "rg_qp.h"

#include <math.h>

#ifdef ROUGHGEN_SINGLE
#define QP_SQRT(x) sqrtf(x)
#define QP_FABS(x) fabsf(x)
#define QP_PRIMAL_TOL 1e-5f
#define QP_DUAL_TOL 1e-7f
#define QP_PIVOT_TOL 1e-6f
#else
#define QP_SQRT(x) sqrt(x)
#define QP_FABS(x) fabs(x)
#define QP_PRIMAL_TOL 1e-10
#define QP_DUAL_TOL 1e-14
#define QP_PIVOT_TOL 1e-12
#endif

#define N_ RG_QP_MAX_N
#define EQ 2      /* sgn of an active equality (row sign +1, multiplier free) */
#define IGNORED 3 /* state of a zero row (checked once, then left out) */
#define ROW_IGNORED (-1) /* make_row: the row is zero and holds as it is */

static int finite(rg_qp_real x) { return x == x && x - x == 0; }

/* 1 if the n entries from p (stride 1) are all finite: x - x is 0 for a finite x and NaN otherwise. */
static int all_finite(const rg_qp_real *p, int n) {
  rg_qp_real s = 0;
  int k;
  for (k = 0; k < n; ++k) s += p[k] - p[k];
  return s == 0;
}

/* The solver's inner product, where nearly all its time goes: four products per pass (fewer
 * instructions per product on a small core), added in order. */
static rg_qp_real dot(const rg_qp_real *a, const rg_qp_real *b, int n) {
  rg_qp_real s = 0;
  int k = 0;
  for (; k + 4 <= n; k += 4) {
    s += a[k] * b[k];
    s += a[k + 1] * b[k + 1];
    s += a[k + 2] * b[k + 2];
    s += a[k + 3] * b[k + 3];
  }
  for (; k < n; ++k) s += a[k] * b[k];
  return s;
}

/* Entries of a row of M before its lead are zero (L^-1 is lower triangular): products of two rows,
 * or of a row and a vector, start at the later lead, so a bound on one variable costs its tail only. */
static int later(int a, int b) { return a > b ? a : b; }

static rg_qp_real row_dot(const rg_qp_work *w, int a, int b) {
  int k0 = later(w->lead[a], w->lead[b]);
  return dot(&w->M[a * N_ + k0], &w->M[b * N_ + k0], w->n - k0);
}

static rg_qp_real row_vec(const rg_qp_work *w, int a, const rg_qp_real *y) {
  int k0 = w->lead[a];
  return dot(&w->M[a * N_ + k0], &y[k0], w->n - k0);
}

static rg_qp_real row_sign(signed char sgn) { return sgn == -1 ? (rg_qp_real)-1 : (rg_qp_real)1; }

/* Gram entry of active rows a and b: (s_a m_a) . (s_b m_b). */
static rg_qp_real gram(const rg_qp_work *w, int a, int b) {
  return row_sign(w->sgn[a]) * row_sign(w->sgn[b]) * row_dot(w, w->act[a], w->act[b]);
}

/* Solve (F D F') y = rhs in place (k active rows). */
static void gram_solve(const rg_qp_work *w, rg_qp_real *y) {
  int i, k, na = w->n_act;
  for (i = 0; i < na; ++i) y[i] -= dot(&w->F[i * N_], y, i);
  for (i = 0; i < na; ++i) y[i] /= w->D[i];
  for (i = na - 1; i >= 0; --i)
    for (k = i + 1; k < na; ++k) y[i] -= w->F[k * N_ + i] * y[k];
}

/* Append row i with sign sgn to the active set. Returns 0, or 1 if the row depends on the active
 * rows (then w->tmp holds the coefficients c with s m_i = sum c_k r_k and nothing is appended). */
static int add_row(rg_qp_work *w, int i, signed char sgn) {
  int k, p, na = w->n_act;
  rg_qp_real s = row_sign(sgn), d = row_dot(w, i, i);
  rg_qp_real *z = w->tmp;
  for (k = 0; k < na; ++k) z[k] = s * row_sign(w->sgn[k]) * row_dot(w, w->act[k], i);
  for (k = 0; k < na; ++k) z[k] -= dot(&w->F[k * N_], z, k);
  for (k = 0; k < na; ++k) d -= z[k] * z[k] / w->D[k];
  if (d <= QP_PIVOT_TOL || na >= w->n) {
    for (k = 0; k < na; ++k) z[k] /= w->D[k];
    for (k = na - 1; k >= 0; --k)
      for (p = k + 1; p < na; ++p) z[k] -= w->F[p * N_ + k] * z[p];
    return 1;
  }
  for (k = 0; k < na; ++k) w->F[na * N_ + k] = z[k] / w->D[k];
  w->D[na] = d;
  w->act[na] = i;
  w->sgn[na] = sgn;
  w->lam[na] = 0;
  w->state[i] = sgn == EQ ? (signed char)EQ : sgn;
  w->n_act = na + 1;
  return 0;
}

/* Remove the active row at position j and refactor the rows after it. */
static void remove_row(rg_qp_work *w, int j) {
  int i, k, p, na = w->n_act - 1;
  w->state[w->act[j]] = 0;
  for (i = j; i < na; ++i) {
    w->act[i] = w->act[i + 1];
    w->sgn[i] = w->sgn[i + 1];
    w->lam[i] = w->lam[i + 1];
    for (k = 0; k < j; ++k) w->F[i * N_ + k] = w->F[(i + 1) * N_ + k];
  }
  w->n_act = na;
  for (i = j; i < na; ++i) {
    for (k = j; k < i; ++k) {
      rg_qp_real g = gram(w, i, k);
      for (p = 0; p < k; ++p) g -= w->F[i * N_ + p] * w->D[p] * w->F[k * N_ + p];
      w->F[i * N_ + k] = g / w->D[k];
    }
    {
      rg_qp_real d = gram(w, i, i);
      for (p = 0; p < i; ++p) d -= w->F[i * N_ + p] * w->F[i * N_ + p] * w->D[p];
      w->D[i] = d > QP_PIVOT_TOL ? d : QP_PIVOT_TOL;
    }
  }
}

/* Add row i; if it depends on the active rows, move the multipliers along the dual's unbounded
 * direction until an inequality's multiplier reaches zero, drop that one and retry. */
static int add_or_exchange(rg_qp_work *w, int i, signed char sgn) {
  rg_qp_real t_new = 0;
  while (add_row(w, i, sgn)) {
    int k, j = -1;
    rg_qp_real t = 0;
    for (k = 0; k < w->n_act; ++k) {
      if (w->sgn[k] != EQ && w->tmp[k] > QP_DUAL_TOL) {
        rg_qp_real r = w->lam[k] / w->tmp[k];
        if (j < 0 || r < t) t = r, j = k;
      }
    }
    if (j < 0) return RG_QP_INFEASIBLE;
    for (k = 0; k < w->n_act; ++k) w->lam[k] -= t * w->tmp[k];
    t_new += t;
    remove_row(w, j);
  }
  w->lam[w->n_act - 1] = t_new; /* the new row enters with the multiplier it gained */
  return RG_QP_OK;
}

/* y = L'^-1 b (L's rows read in order). */
static void back_solve(const rg_qp_work *w, const rg_qp_real *b, rg_qp_real *y) {
  int i, k, n = w->n;
  for (i = 0; i < n; ++i) y[i] = b[i];
  for (i = n - 1; i >= 0; --i) {
    const rg_qp_real *li = &w->L[i * N_];
    rg_qp_real yi = y[i] / li[i];
    y[i] = yi;
    for (k = 0; k < i; ++k) y[k] -= li[k] * yi;
  }
}

/* Make row i of M when a solve first needs it: (L^-1 a_i)' normalised, and its bounds scaled to
 * match. Returns RG_QP_OK; or, for a numerically zero row (then ignored, as setup ignores a zero
 * row), ROW_IGNORED if it holds as it is and RG_QP_INFEASIBLE if nothing can satisfy it. */
static int make_row(rg_qp_work *w, int i) {
  rg_qp_real *mi = &w->M[i * N_], nrm;
  const rg_qp_real *ai = &w->A[i * w->n];
  int j, n = w->n, first = w->lead[i];
  if (w->made[i]) return RG_QP_OK;
  for (j = 0; j < first; ++j) mi[j] = 0;
  for (j = first; j < n; ++j) mi[j] = (ai[j] - dot(&w->L[j * N_ + first], &mi[first], j - first)) / w->L[j * N_ + j];
  nrm = QP_SQRT(row_dot(w, i, i));
  if (!(nrm > QP_PIVOT_TOL)) {
    w->state[i] = IGNORED;
    return w->dlo[i] > QP_PRIMAL_TOL || w->dhi[i] < -QP_PRIMAL_TOL ? RG_QP_INFEASIBLE : ROW_IGNORED;
  }
  for (j = first; j < n; ++j) mi[j] /= nrm;
  if (w->dlo[i] > -RG_QP_INF) w->dlo[i] /= nrm;
  if (w->dhi[i] < RG_QP_INF) w->dhi[i] /= nrm;
  w->made[i] = 1;
  return RG_QP_OK;
}

/* H = LL', v = L^-1 g and z = L'^-1 v (so that a_i . z = (L^-1 a_i) . v), and each row's bounds
 * shifted by it; the rows of M are made only when needed (make_row). */
static int setup(rg_qp_work *w, const rg_qp_real *H, const rg_qp_real *g, const rg_qp_real *A, const rg_qp_real *lo,
                 const rg_qp_real *hi) {
  int i, j, n = w->n;
  for (i = 0; i < n; ++i)
    if (!all_finite(&H[i * n], i + 1)) return RG_QP_NOT_FINITE;
  for (i = 0; i < n; ++i) { /* H = LL', row by row; four entries of a row per pass over it */
    rg_qp_real *li = &w->L[i * N_], d;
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
      li[j] = s0 / l0[j];
      s1 -= li[j] * l1[j];
      s2 -= li[j] * l2[j];
      s3 -= li[j] * l3[j];
      li[j + 1] = s1 / l1[j + 1];
      s2 -= li[j + 1] * l2[j + 1];
      s3 -= li[j + 1] * l3[j + 1];
      li[j + 2] = s2 / l2[j + 2];
      s3 -= li[j + 2] * l3[j + 2];
      li[j + 3] = s3 / l3[j + 3];
    }
    for (; j < i; ++j) li[j] = (H[i * n + j] - dot(li, &w->L[j * N_], j)) / w->L[j * N_ + j];
    d = H[i * n + i] - dot(li, li, i);
    if (!(d > 0)) return RG_QP_NOT_CONVEX;
    li[i] = QP_SQRT(d);
  }
  if (!all_finite(g, n)) return RG_QP_NOT_FINITE;
  for (i = 0; i < n; ++i) w->v[i] = (g[i] - dot(&w->L[i * N_], w->v, i)) / w->L[i * N_ + i]; /* v = L^-1 g */
  back_solve(w, w->v, w->z);
  w->A = A;
  for (i = 0; i < w->m; ++i) {
    int first = 0;
    rg_qp_real mv;
    if (!all_finite(&A[i * n], n)) return RG_QP_NOT_FINITE;
    while (first < n && A[i * n + first] == 0) ++first;
    if (lo[i] != lo[i] || hi[i] != hi[i] || lo[i] > hi[i]) return lo[i] > hi[i] ? RG_QP_INFEASIBLE : RG_QP_NOT_FINITE;
    w->lead[i] = first;
    w->made[i] = 0;
    w->state[i] = 0;
    if (first == n) { /* 0 in [lo, hi] or nothing can satisfy it */
      if (lo[i] > QP_PRIMAL_TOL || hi[i] < -QP_PRIMAL_TOL) return RG_QP_INFEASIBLE;
      w->state[i] = IGNORED;
      continue;
    }
    mv = dot(&A[i * n + first], &w->z[first], n - first);
    w->dlo[i] = lo[i] <= -RG_QP_INF ? (rg_qp_real)-RG_QP_INF : lo[i] + mv;
    w->dhi[i] = hi[i] >= RG_QP_INF ? (rg_qp_real)RG_QP_INF : hi[i] + mv;
  }
  return RG_QP_OK;
}

static int is_eq(const rg_qp_work *w, int i) { return w->dlo[i] == w->dhi[i]; }

static int cold_start(rg_qp_work *w) {
  int i;
  w->n_act = 0;
  for (i = 0; i < w->m; ++i) {
    int made;
    if (w->state[i] != 0 || !is_eq(w, i)) continue;
    made = make_row(w, i);
    if (made == RG_QP_INFEASIBLE) return made;
    if (made == RG_QP_OK) (void)add_row(w, i, EQ);
  }
  return RG_QP_OK;
}

unsigned long rg_qp_work_size(void) { return (unsigned long)sizeof(rg_qp_work); }
int rg_qp_iterations(const rg_qp_work *w) { return w->iterations; }
int rg_qp_warm_used(const rg_qp_work *w) { return w->warm_used; }

void rg_qp_reset(rg_qp_work *w) {
  w->n_act = 0;
  w->n_act_orig = 0;
  w->iterations = 0;
  w->warm_used = 0;
}

/* The dual active-set solve on contiguous data (n x n, m x n), from the given warm active set. */
static int solve_core(rg_qp_work *w, int n, int m, const rg_qp_real *H, const rg_qp_real *g, const rg_qp_real *A,
                      const rg_qp_real *lo, const rg_qp_real *hi, const int *prev_act, const signed char *prev_sgn,
                      int prev_n, int max_iter, rg_qp_real *x) {
  int i, k, it, status;
  w->n = n;
  w->m = m;
  w->n_act = 0;
  w->iterations = 0;
  w->warm_used = 0;
  status = setup(w, H, g, A, lo, hi);
  if (status != RG_QP_OK) return status;
  if (max_iter <= 0) max_iter = 4 * (n + m);

  if (prev_n > 0) { /* warm start: the previous active set if it is dual feasible here */
    int ok = 1;
    for (k = 0; k < prev_n && ok; ++k) {
      int r = prev_act[k];
      signed char s = prev_sgn[k];
      if (w->state[r] != 0 || (s == EQ) != is_eq(w, r)) continue;
      if (s != EQ && ((s == 1 && w->dhi[r] >= RG_QP_INF) || (s == -1 && w->dlo[r] <= -RG_QP_INF))) continue;
      status = make_row(w, r);
      if (status == RG_QP_INFEASIBLE) return status;
      if (status == RG_QP_OK) (void)add_row(w, r, s);
    }
    for (k = 0; k < w->n_act; ++k) {
      int r = w->act[k];
      w->lam_star[k] = w->sgn[k] == -1 ? w->dlo[r] : -w->dhi[r];
    }
    gram_solve(w, w->lam_star);
    for (k = 0; k < w->n_act; ++k) {
      if (w->sgn[k] != EQ && w->lam_star[k] < 0) ok = 0;
    }
    if (ok) {
      for (k = 0; k < w->n_act; ++k) w->lam[k] = w->lam_star[k];
      w->warm_used = 1;
    } else {
      for (k = 0; k < w->n_act; ++k) w->state[w->act[k]] = 0;
      status = cold_start(w);
    }
  } else {
    status = cold_start(w);
  }
  if (status != RG_QP_OK) return status;

  for (it = 0; it < max_iter; ++it) {
    int j = -1, worst = -1;
    rg_qp_real alpha = 1, viol = QP_PRIMAL_TOL;
    signed char wsgn = 0;
    w->iterations = it + 1;
    for (k = 0; k < w->n_act; ++k) { /* lam* = -G^-1 b */
      int r = w->act[k];
      w->lam_star[k] = w->sgn[k] == -1 ? w->dlo[r] : -w->dhi[r];
    }
    gram_solve(w, w->lam_star);
    for (k = 0; k < w->n_act; ++k) {
      if (w->sgn[k] != EQ && w->lam_star[k] < -QP_DUAL_TOL) {
        rg_qp_real a = w->lam[k] / (w->lam[k] - w->lam_star[k]);
        if (j < 0 || a < alpha) alpha = a, j = k;
      }
    }
    if (j >= 0) { /* step towards lam* until a multiplier reaches zero; drop it */
      for (k = 0; k < w->n_act; ++k) w->lam[k] += alpha * (w->lam_star[k] - w->lam[k]);
      remove_row(w, j);
      continue;
    }
    for (k = 0; k < w->n_act; ++k) w->lam[k] = w->sgn[k] == EQ || w->lam_star[k] > 0 ? w->lam_star[k] : 0;
    for (i = 0; i < n; ++i) w->u[i] = 0;
    for (k = 0; k < w->n_act; ++k) {
      const rg_qp_real *mr = &w->M[w->act[k] * N_];
      rg_qp_real c = w->lam[k] * row_sign(w->sgn[k]);
      for (i = w->lead[w->act[k]]; i < n; ++i) w->u[i] -= c * mr[i];
    }
    back_solve(w, w->u, w->y); /* a row's product with u is a_i . y over its norm */
    for (i = 0; i < m; ++i) { /* the most violated inactive row */
      rg_qp_real mu;
      if (w->state[i] != 0) continue;
      if (!w->made[i]) { /* its raw violation has the sign of the scaled one: make it only if positive */
        int k0 = w->lead[i];
        rg_qp_real r = dot(&A[i * n + k0], &w->y[k0], n - k0);
        if (!(r - w->dhi[i] > 0 || w->dlo[i] - r > 0)) continue;
        status = make_row(w, i);
        if (status == RG_QP_INFEASIBLE) return status;
        if (status == ROW_IGNORED) continue;
      }
      mu = row_vec(w, i, w->u);
      if (mu - w->dhi[i] > viol) viol = mu - w->dhi[i], worst = i, wsgn = is_eq(w, i) ? (signed char)EQ : 1;
      if (w->dlo[i] - mu > viol) viol = w->dlo[i] - mu, worst = i, wsgn = is_eq(w, i) ? (signed char)EQ : -1;
    }
    if (worst < 0) { /* optimal: x = L'^-1 (u - v) = y - z */
      for (i = 0; i < n; ++i) x[i] = w->y[i] - w->z[i];
      for (i = 0; i < n; ++i)
        if (!finite(x[i])) return RG_QP_NOT_FINITE;
      return RG_QP_OK;
    }
    if (wsgn == EQ && w->dlo[worst] - row_vec(w, worst, w->u) > 0) {
      /* an equality violated from below enters as a lower bound row with a free multiplier: flip */
      for (i = 0; i < n; ++i) w->M[worst * N_ + i] = -w->M[worst * N_ + i];
      w->dlo[worst] = -w->dlo[worst];
      w->dhi[worst] = w->dlo[worst];
    }
    status = add_or_exchange(w, worst, wsgn);
    if (status != RG_QP_OK) return status;
  }
  return RG_QP_MAX_ITER;
}

/* H(i, j) from the lower triangle of the n x n row-major H. */
static rg_qp_real lower(const rg_qp_real *H, int n, int i, int j) { return i >= j ? H[i * n + j] : H[j * n + i]; }

int rg_qp_solve(rg_qp_work *w, int n, int m, const rg_qp_real *H, const rg_qp_real *g, const rg_qp_real *A,
                const rg_qp_real *lo, const rg_qp_real *hi, int warm, int max_iter, rg_qp_real *x) {
  int i, j, k, a, nf = 0, nfix = 0, mr = 0, prev_n = 0, status;
  int prev_act[N_];
  signed char prev_sgn[N_];
  if (n < 1 || n > RG_QP_MAX_N || m < 0 || m > RG_QP_MAX_M) return RG_QP_BAD_SIZE;
  if (warm && w->n_orig == n && w->m_orig == m) prev_n = w->n_act_orig;
  for (j = 0; j < n; ++j) w->fixed[j] = 0;
  for (i = 0; i < m; ++i) { /* a row with one non-zero and equal finite bounds fixes its variable */
    int nz = 0, col = -1;
    w->red_row[i] = 0;
    if (lo[i] == hi[i] && finite(lo[i])) {
      for (j = 0; j < n && nz < 2; ++j)
        if (A[i * n + j] != 0) ++nz, col = j;
    }
    if (nz == 1 && !w->fixed[col] && finite(A[i * n + col])) {
      w->fixed[col] = 1;
      w->xfix[col] = lo[i] / A[i * n + col];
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
  w->n_act_orig = 0;
  for (a = 0; a < nf && nfix > 0; ++a) { /* the free variables' problem, the fixed ones' terms moved to g and the bounds */
    int fa = w->free_idx[a];
    rg_qp_real s = g[fa];
    for (j = 0; j < nfix; ++j) s += lower(H, n, fa, w->fixed_idx[j]) * w->xfix[w->fixed_idx[j]];
    w->gr[a] = s;
    for (k = 0; k <= a; ++k) w->Hr[a * nf + k] = H[fa * n + w->free_idx[k]]; /* fa >= free_idx[k]: lower */
  }
  for (k = 0; k < mr && nfix > 0; ++k) {
    int r = w->orig_row[k];
    rg_qp_real shift = 0;
    for (j = 0; j < nfix; ++j) shift += A[r * n + w->fixed_idx[j]] * w->xfix[w->fixed_idx[j]];
    for (a = 0; a < nf; ++a) w->Ar[k * nf + a] = A[r * n + w->free_idx[a]];
    w->lor[k] = lo[r] <= -RG_QP_INF ? lo[r] : lo[r] - shift;
    w->hir[k] = hi[r] >= RG_QP_INF ? hi[r] : hi[r] - shift;
  }
  if (nf == 0) { /* everything fixed: the other rows must hold as they are */
    for (k = 0; k < mr; ++k)
      if (w->lor[k] > QP_PRIMAL_TOL || w->hir[k] < -QP_PRIMAL_TOL) return RG_QP_INFEASIBLE;
    for (j = 0; j < n; ++j) x[j] = w->xfix[j];
    w->iterations = 0;
    w->warm_used = 0;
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
  if (nfix == 0) /* nothing fixed: the problem as given (and every row kept) */
    status = solve_core(w, n, m, H, g, A, lo, hi, prev_act, prev_sgn, prev_n, max_iter, w->xr);
  else
    status = solve_core(w, nf, mr, w->Hr, w->gr, w->Ar, w->lor, w->hir, prev_act, prev_sgn, prev_n, max_iter, w->xr);
  for (k = 0; k < w->n_act; ++k) w->act_orig[k] = w->orig_row[w->act[k]], w->sgn_orig[k] = w->sgn[k];
  w->n_act_orig = status == RG_QP_OK ? w->n_act : 0;
  if (status != RG_QP_OK) return status;
  for (a = 0; a < nf; ++a) x[w->free_idx[a]] = w->xr[a];
  for (j = 0; j < n; ++j)
    if (w->fixed[j]) x[j] = w->xfix[j];
  return RG_QP_OK;
}
