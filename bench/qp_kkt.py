"""Whether a point solves ``min 1/2 x'Hx + g'x  s.t.  lo <= Ax <= hi``, judged from the point alone.

A solver's word is not taken: the rows the point holds at a bound are found, multipliers of the
right signs are fitted to the stationarity condition by bounded least squares, and what is left is
reported relative to the terms that make it, so the judgement does not change when the problem is
scaled. The same judge grades every solver of a comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from base.contract import QP_INF


@dataclass(frozen=True)
class KKT:
    primal: float  #: the largest miss of a bound, relative to |a_i|_1 |x|_inf + |bound|
    dual: float  #: what is left of Hx + g + A'y at the best multipliers, relative to the largest of
    #: |H|_inf |x|_inf, |g|_inf and |A'y|

    def holds(self, tol: float) -> bool:
        return self.primal <= tol and self.dual <= tol


def _bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    has_lo, has_hi = lo > -QP_INF, hi < QP_INF
    return has_lo, has_hi


def kkt(H, g, A, lo, hi, x, active_tol: float = 1e-7) -> KKT:
    """The relative primal and dual residuals of ``x``; a row counts as held at a bound when it is
    within ``active_tol`` of it (relative to its terms)."""
    H, g, A, lo, hi, x = (np.asarray(a, dtype=float) for a in (H, g, A, lo, hi, x))
    if not np.all(np.isfinite(x)):
        return KKT(np.inf, np.inf)
    has_lo, has_hi = _bounds(lo, hi)
    ax = A @ x
    scale = np.abs(A).sum(axis=1) * np.max(np.abs(x), initial=0.0) + np.maximum(
        np.where(has_lo, np.abs(lo), 0), np.where(has_hi, np.abs(hi), 0)
    )
    scale = np.maximum(scale, np.finfo(float).tiny)
    miss = np.maximum(np.where(has_lo, lo - ax, 0), np.where(has_hi, ax - hi, 0))
    primal = float(np.max(miss / scale, initial=0.0))
    at_lo = has_lo & (ax - lo <= active_tol * scale)
    at_hi = has_hi & (hi - ax <= active_tol * scale)
    rows = np.flatnonzero(at_lo | at_hi)
    hx = H @ x
    r = hx + g
    # r + A_act' y = 0 with y >= 0 at an upper bound, y <= 0 at a lower one, free at both (an equality)
    lb = np.where(at_lo[rows], -np.inf, 0.0)
    ub = np.where(at_hi[rows], np.inf, 0.0)
    y = np.zeros(len(rows))
    if len(rows):
        y = lsq_linear(A[rows].T, -r, bounds=(lb, ub), method="bvls", lsq_solver="exact", tol=1e-15).x
    aty = A[rows].T @ y
    left = r + aty
    xmax = float(np.max(np.abs(x), initial=0.0))
    terms = max(
        float(np.max(np.abs(H).sum(axis=1), initial=0.0)) * xmax,  # |H|_inf |x|_inf
        float(np.max(np.abs(g), initial=0.0)),
        float(np.max(np.abs(A[rows].T) @ np.abs(y), initial=0.0)),
        np.finfo(float).tiny,
    )
    dual = float(np.max(np.abs(left), initial=0.0) / terms)
    return KKT(primal, dual)


def objective(H, g, x) -> float:
    return float(0.5 * x @ H @ x + g @ x)
