/* rg_qp.h: a dense dual active-set QP solver for small embedded problems.
 *
 *   minimise  1/2 x'Hx + g'x   subject to  lo <= A x <= hi
 *
 * H (n x n, symmetric positive definite, only its lower triangle is read) and
 * A (m x n) are dense and row-major. A row with lo == hi is an equality; an
 * infinite bound (beyond +-RG_QP_INF) is absent. The problem is turned into a
 * least-distance problem (u = L'x + L^-1 g with H = LL') and its dual is solved
 * by adding the most violated constraint and dropping blocking multipliers,
 * keeping an LDL' factor of the active rows' Gram matrix up to date.
 *
 * The rows L^-1 a_i are made only when a solve needs them: the warm start's, the
 * equalities', and those whose violation is positive at some iterate (its sign does
 * not depend on the row's scaling), so a row that stays slack costs one product.
 *
 * Fixed variables (a row with one non-zero coefficient and equal bounds, such
 * as the contact forces of a foot in the air) are eliminated first, so the
 * solve works on the free variables and the remaining rows only.
 *
 * Warm start: the active set of the previous solve is kept in the workspace and
 * tried first (rg_qp_solve with warm != 0); if it is not dual feasible for the
 * new data, the solve starts again from the equalities alone.
 *
 * C99, no allocation, no I/O. Precision follows ROUGHGEN_SINGLE like the
 * generated code. The workspace is large: give it static storage. */
#ifndef RG_QP_H
#define RG_QP_H

#ifdef ROUGHGEN_SINGLE
typedef float rg_qp_real;
#else
typedef double rg_qp_real;
#endif

/* The compiled limits (RG_QP_MAX_N, RG_QP_MAX_M), RG_QP_INF, the status codes and
 * the entry points are declared once in roughgen's contract and rendered into
 * rg_qp_contract.h, which roughgen writes beside this file. */
#include "rg_qp_contract.h"

struct rg_qp_work {
  rg_qp_real L[RG_QP_MAX_N * RG_QP_MAX_N];  /* H = L L' */
  rg_qp_real M[RG_QP_MAX_M * RG_QP_MAX_N];  /* rows (L^-1 a_i)', normalised */
  int lead[RG_QP_MAX_M];                    /* M's row i (and a_i) is zero before column lead[i] */
  signed char made[RG_QP_MAX_M];            /* M's row i is made (only the rows a solve needs are) */
  const rg_qp_real *A;                      /* the constraint rows of the solve under way */
  rg_qp_real y[RG_QP_MAX_N], z[RG_QP_MAX_N]; /* L'^-1 u and L'^-1 v */
  rg_qp_real dlo[RG_QP_MAX_M], dhi[RG_QP_MAX_M];
  rg_qp_real v[RG_QP_MAX_N], u[RG_QP_MAX_N];
  rg_qp_real F[RG_QP_MAX_N * RG_QP_MAX_N];  /* unit lower factor of the active Gram matrix */
  rg_qp_real D[RG_QP_MAX_N];
  rg_qp_real lam[RG_QP_MAX_N], lam_star[RG_QP_MAX_N], tmp[RG_QP_MAX_N], tmp2[RG_QP_MAX_N];
  int act[RG_QP_MAX_N];       /* active rows, in order of addition */
  signed char sgn[RG_QP_MAX_N]; /* +1: upper bound active, -1: lower bound, 0: equality */
  signed char state[RG_QP_MAX_M];
  int n_act, n, m;
  /* elimination of fixed variables, and the last active set by original row */
  rg_qp_real Hr[RG_QP_MAX_N * RG_QP_MAX_N], Ar[RG_QP_MAX_M * RG_QP_MAX_N];
  rg_qp_real gr[RG_QP_MAX_N], lor[RG_QP_MAX_M], hir[RG_QP_MAX_M], xr[RG_QP_MAX_N], xfix[RG_QP_MAX_N];
  int free_idx[RG_QP_MAX_N], fixed_idx[RG_QP_MAX_N], red_row[RG_QP_MAX_M], orig_row[RG_QP_MAX_M];
  int act_orig[RG_QP_MAX_N];
  signed char fixed[RG_QP_MAX_N], sgn_orig[RG_QP_MAX_N];
  int n_act_orig, n_orig, m_orig;
  int iterations; /* of the last solve */
  int warm_used;  /* 1 if the last solve kept its warm start */
};

#endif /* RG_QP_H */
