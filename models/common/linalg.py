"""Symbolic linear algebra that unrolls to fixed-size, branch-free C (no LAPACK on the target)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

#: Anything CasADi accepts where a symbolic expression is expected.
Sym = ca.SX | ca.DM


def skew(v: Sym) -> ca.SX:
    """Cross-product matrix: ``skew(a) @ b == a x b``."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def rot_rpy(rpy: Sym) -> ca.SX:
    """Body-to-world rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` (the URDF/PyBullet convention)."""
    cr, sr = ca.cos(rpy[0]), ca.sin(rpy[0])
    cp, sp = ca.cos(rpy[1]), ca.sin(rpy[1])
    cy, sy = ca.cos(rpy[2]), ca.sin(rpy[2])
    return ca.vertcat(
        ca.horzcat(cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        ca.horzcat(sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        ca.horzcat(-sp, cp * sr, cp * cr),
    )


def sym_entries(a: ca.SX) -> list[list[ca.SX]]:
    """Dense nested list of the entries of a square matrix (zeros stay structural)."""
    n = a.shape[0]
    return [[a[i, j] for j in range(n)] for i in range(n)]


def cholesky_solve(a: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``a x = b`` for symmetric positive definite ``a`` by an unrolled Cholesky factorisation."""
    n = a.shape[0]
    low = [[ca.SX(0)] * n for _ in range(n)]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s = s - low[j][k] * low[j][k]
        low[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s = s - low[i][k] * low[j][k]
            low[i][j] = s / low[j][j]
    cols = []
    for c in range(b.shape[1]):
        y = [ca.SX(0)] * n
        for i in range(n):
            s = b[i, c]
            for k in range(i):
                s = s - low[i][k] * y[k]
            y[i] = s / low[i][i]
        x = [ca.SX(0)] * n
        for i in reversed(range(n)):
            s = y[i]
            for k in range(i + 1, n):
                s = s - low[k][i] * x[k]
            x[i] = s / low[i][i]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def tridiagonalize(g: ca.SX) -> tuple[list[ca.SX], list[ca.SX]]:
    """Householder reduction of a symmetric matrix to tridiagonal form: (diagonal, off-diagonal)."""
    n = g.shape[0]
    a = sym_entries(g)
    for k in range(n - 2):
        idx = list(range(k + 1, n))
        x = [a[i][k] for i in idx]
        norm = ca.sqrt(sum(xi * xi for xi in x))
        alpha = ca.if_else(x[0] >= 0, -norm, norm)
        v = [x[0] - alpha, *x[1:]]
        vv = sum(vi * vi for vi in v)
        beta = ca.if_else(vv == 0, 0, 2 / ca.if_else(vv == 0, 1, vv))
        p = [beta * sum(a[i][j] * v[jj] for jj, j in enumerate(idx)) for i in idx]
        kk = beta / 2 * sum(vi * pi for vi, pi in zip(v, p, strict=True))
        w = [pi - kk * vi for pi, vi in zip(p, v, strict=True)]
        for ii, i in enumerate(idx):
            for jj, j in enumerate(idx):
                if jj >= ii:
                    a[i][j] = a[i][j] - v[ii] * w[jj] - w[ii] * v[jj]
                    a[j][i] = a[i][j]
        # Column k is now alpha e_1 where no reflection was needed (v = 0) this keeps x.
        a[k + 1][k] = a[k][k + 1] = ca.if_else(vv == 0, x[0], alpha)
        for i in idx[1:]:
            a[i][k] = a[k][i] = ca.SX(0)
    return [a[i][i] for i in range(n)], [a[i][i + 1] for i in range(n - 1)]


def tridiag_eig_min(g: ca.SX, bisections: int, newton: int) -> ca.SX:
    """Smallest eigenvalue of a symmetric positive semi-definite matrix, branch-free.

    Householder tridiagonalisation, then bisection on the Sturm pivots of
    ``T - lambda I`` over ``[0, min diag T]`` (all pivots positive iff lambda is
    below the smallest eigenvalue), then Newton steps on ``det(T - lambda I)``
    from the lower bracket end: for a real-rooted polynomial they rise
    monotonically to the smallest root, so they refine without overshooting.
    """
    d, e = tridiagonalize(g)
    e2 = [ei * ei for ei in e]
    tiny = 1e-30
    lo = ca.SX(0)
    hi = d[0]
    for di in d[1:]:
        hi = ca.fmin(hi, di)
    hi = ca.fmax(hi, 0)
    for _ in range(bisections):
        mid = (lo + hi) / 2
        q = d[0] - mid
        below = q > 0
        for i in range(1, len(d)):
            q = d[i] - mid - e2[i - 1] / ca.fmax(q, tiny)
            below = ca.logic_and(below, q > 0)
        lo = ca.if_else(below, mid, lo)
        hi = ca.if_else(below, hi, mid)
    lam = lo
    for _ in range(newton):
        q = ca.fmax(d[0] - lam, tiny)
        dq = ca.SX(-1)
        ratio = dq / q
        for i in range(1, len(d)):
            r = e2[i - 1] / q
            dq = -1 + r / q * dq
            q = ca.fmax(d[i] - lam - r, tiny)
            ratio = ratio + dq / q
        lam = ca.fmin(hi, lam - 1 / ca.fmin(ratio, -tiny))
    return lam


def expm_numeric(a: np.ndarray, terms: int = 20) -> np.ndarray:
    """Matrix exponential of a constant matrix (scaling and squaring of a Taylor series).

    For build-time constants (discretising a model with fixed coefficients); not symbolic.
    """
    a = np.asarray(a, dtype=float)
    norm = float(np.max(np.sum(np.abs(a), axis=1))) if a.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    x = a / 2.0**squarings
    out, term = np.eye(len(a)), np.eye(len(a))
    for k in range(1, terms + 1):
        term = term @ x / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def zoh(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation ``(A_d, B_d)`` of ``x' = A x + B u`` over ``ts`` (constant A, B)."""
    n, m = np.shape(b)
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = expm_numeric(aug * ts)
    return e[:n, :n], e[:n, n:]


def clip(x: ca.SX, lo: float | Sym, hi: float | Sym) -> ca.SX:
    """``x`` limited to ``[lo, hi]``, but NaN stays NaN (``fmin``/``fmax`` would turn it into a bound): a
    command clipped with it cannot hide a failed computation from the step's finite check."""
    return ca.if_else(x > hi, hi, ca.if_else(x < lo, lo, x))


def rot_rpy_np(rpy: Any) -> np.ndarray:
    """:func:`rot_rpy` in numpy: body-to-world ``Rz(yaw) Ry(pitch) Rx(roll)``, (3, 3) for one ``rpy``,
    (N, 3, 3) for the rows of an (N, 3) array."""
    a = np.asarray(rpy, dtype=float)
    if not (a.ndim == 2 and a.shape[1] == 3):
        a = a.ravel()
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    cy, sy = np.cos(a[..., 2]), np.sin(a[..., 2])
    rows = (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)
