/* rg_qp.h: a dense dual active-set QP solver for small embedded problems.
 *
 *   minimise  1/2 x'Hx + g'x   subject to  lo <= A x <= hi
 *
 * H (n x n, symmetric positive definite, only its lower triangle is read) and
 * A (m x n) are dense and row-major. A row with lo == hi is an equality. A
 * bound beyond +-RG_QP_INF is absent (decided on the raw lo and hi); a lower
 * bound at or above +RG_QP_INF, or an upper one at or below -RG_QP_INF, cannot
 * hold (INFEASIBLE). A zero row holds when 0 is within its bounds.
 *
 * The problem is turned into a least-distance problem (u = L'x + L^-1 g with
 * H = LL') and its dual is solved by adding the most violated constraint and
 * dropping blocking multipliers, keeping an LDL' factor of the active rows' Gram
 * matrix up to date (a row leaving is a rank-one update, O(k^2)). The answer is
 * refined once in x-space on the active rows and checked on every row against
 * its raw bounds before OK is returned. A solve that runs out of iterations while
 * x keeps finding misses u cannot see (the shift by a.H^-1 g has swallowed the
 * digits: an unconstrained minimum far beyond the rows) says NUMERICAL.
 *
 * Every tolerance is relative: to the iterate and each row's bound magnitude in
 * the row's own units (primal), to the largest multiplier (dual), to H's
 * diagonal (a Cholesky pivot at or below 1e-14 of its diagonal entry is
 * NOT_CONVEX, so a singular H scaled by any diagonal is still refused). A row
 * that depends on the active rows and cannot enter is decided by a Farkas
 * certificate: INFEASIBLE only when the certificate holds beyond rounding,
 * redundant (it holds) when its gap is within rounding, NUMERICAL when neither
 * can be told at the working precision. No row is dropped without a status.
 *
 * The rows L^-1 a_i are made only when a solve needs them: the warm start's, the
 * equalities', and those whose violation is positive at some iterate (its sign does
 * not depend on the row's scaling), so a row that stays slack costs one product per
 * iteration, until the iterations that tested rows not made outnumber them: then
 * all are made (an iteration's test in x costs about what making a row does).
 *
 * A build that defines RG_QP_CLOCK as the name of a cycle counter, a function
 * uint32_t RG_QP_CLOCK(void) (the Cortex-M4 app: rg_port_cycles), times the parts
 * of each solve (RG_QP_PART_...): rg_qp_part_cycles reads the last solve's. Other
 * builds read 0.
 *
 * Fixed variables (a row with one non-zero coefficient and equal bounds, such
 * as the contact forces of a foot in the air) are eliminated first, so the
 * solve works on the free variables and the remaining rows only. With every
 * variable fixed, H must still be positive definite (unless the proximal option
 * is on) and the other rows must hold.
 *
 * Warm start (rg_qp_solve with warm != 0): the previous solve's active rows are
 * kept where they still apply, and those whose multipliers turn negative on the
 * new data are dropped, the most negative first, until the kept set is dual
 * feasible; the solve goes on from there. rg_qp_warm_used tells how many were kept.
 *
 * Proximal option (rg_qp_set_proximal(w, eps, max_outer), off by default): when H
 * is singular or ill-conditioned (a pivot below 1e-8 of its diagonal entry), the
 * solve iterates x_{k+1} = argmin of the problem with H + e I and g - e x_k
 * (e = eps times H's largest diagonal entry), each warm-started from the last,
 * until what a step leaves of the stationarity of the problem as given,
 * e |x_k+1 - x_k|, is within 1e-12 of |H||x| + |g| (MAX_ITER after max_outer).
 * A well-conditioned H is solved directly either way.
 *
 * C99, no allocation, no I/O. Precision follows ROUGHGEN_SINGLE like the
 * generated code. The workspace is large: give it static storage. Its size
 * follows RG_QP_MAX_N and RG_QP_MAX_M, which a build may set (-D) to fit its
 * problems: about 8 (3 N^2 + 2 M N) bytes in double precision. */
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

#include <stdint.h>

struct rg_qp_work {
  rg_qp_real L[RG_QP_MAX_N * RG_QP_MAX_N];  /* H = L L' */
  rg_qp_real rd[RG_QP_MAX_N];               /* 1 / L's diagonal */
  rg_qp_real M[RG_QP_MAX_M * RG_QP_MAX_N];  /* rows (L^-1 a_i)', normalised, row i at M + i n (packed) */
  rg_qp_real nrm[RG_QP_MAX_M];              /* ||L^-1 a_i|| of each made row */
  rg_qp_real bscale[RG_QP_MAX_M];           /* the scale of a row's bound and shift, in its units */
  rg_qp_real asum[RG_QP_MAX_M];             /* |a_i|_1 */
  signed char bnd[RG_QP_MAX_M];             /* which bounds a row has, and if it is an equality */
  int lead[RG_QP_MAX_M];                    /* M's row i (and a_i) is zero before column lead[i] */
  signed char made[RG_QP_MAX_M];            /* M's row i is made (only the rows a solve needs are) */
  const rg_qp_real *A, *lo, *hi;            /* the constraint rows of the solve under way */
  rg_qp_real unorm;                         /* ||u|| at the last iterate */
  rg_qp_real y[RG_QP_MAX_N], z[RG_QP_MAX_N]; /* L'^-1 u and L'^-1 v */
  rg_qp_real xt[RG_QP_MAX_N];                /* y - z: the iterate in x, for the rows not made */
  rg_qp_real dlo[RG_QP_MAX_M], dhi[RG_QP_MAX_M];
  rg_qp_real v[RG_QP_MAX_N], u[RG_QP_MAX_N];
  rg_qp_real F[RG_QP_MAX_N * RG_QP_MAX_N];  /* unit lower factor of the active Gram matrix */
  rg_qp_real D[RG_QP_MAX_N], rD[RG_QP_MAX_N]; /* and 1 / D */
  rg_qp_real fw[RG_QP_MAX_N];               /* F fw = -beta, its first fw_ok entries current */
  int fw_ok;
  rg_qp_real lam[RG_QP_MAX_N], lam_star[RG_QP_MAX_N], tmp[RG_QP_MAX_N], tmp2[RG_QP_MAX_N];
  int act[RG_QP_MAX_N];       /* active rows, in order of addition */
  signed char sgn[RG_QP_MAX_N]; /* +1: upper bound active, -1: lower (an equality's multiplier is free) */
  signed char marg[RG_QP_MAX_N]; /* 1: it entered on a miss of rounding size */
  signed char state[RG_QP_MAX_M];
  signed char swaps[RG_QP_MAX_M]; /* exchanges a row has entered by that moved no multiplier */
  signed char again[RG_QP_MAX_M]; /* times the check in x-space has taken the row back */
  int n_act, n, m;
  int n_unmade; /* rows of the solve under way whose M row is not made yet */
  int lazy_its; /* its iterations that tested rows not made in x */
  int todo[RG_QP_MAX_M];        /* the rows an iteration tests */
  int fresh_rows[RG_QP_MAX_M];  /* the rows it found violated before they were made */
  rg_qp_real mu[RG_QP_MAX_M];   /* and their products with u */
  /* elimination of fixed variables, and the last active set by original row */
  rg_qp_real Hr[RG_QP_MAX_N * RG_QP_MAX_N], Ar[RG_QP_MAX_M * RG_QP_MAX_N];
  rg_qp_real gr[RG_QP_MAX_N], lor[RG_QP_MAX_M], hir[RG_QP_MAX_M], xr[RG_QP_MAX_N], xfix[RG_QP_MAX_N];
  rg_qp_real xo[RG_QP_MAX_N]; /* the answer in the original variables, checked on the original rows */
  int free_idx[RG_QP_MAX_N], fixed_idx[RG_QP_MAX_N], red_row[RG_QP_MAX_M], orig_row[RG_QP_MAX_M];
  int act_orig[RG_QP_MAX_N];
  signed char fixed[RG_QP_MAX_N], sgn_orig[RG_QP_MAX_N];
  int n_act_orig, n_orig, m_orig;
  int iterations; /* of the last solve (all its proximal steps) */
  int warm_used;  /* active rows the last solve kept from its warm start */
  /* the proximal option: relative eps (0: off), outer limit, outer steps of the last solve */
  rg_qp_real prox, gp[RG_QP_MAX_N], xp[RG_QP_MAX_N];
  int prox_max, prox_iterations;
  /* the parts' cycles of the last solve (with RG_QP_CLOCK), the clock at the last mark, the part
   * under way */
  uint32_t part_cycles[RG_QP_N_PARTS], mark;
  int part;
};

#endif /* RG_QP_H */
