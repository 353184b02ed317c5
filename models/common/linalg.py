"""Symbolic linear algebra that unrolls to fixed-size, branch-free C (no LAPACK on the target)."""

from __future__ import annotations

import casadi as ca


def skew(v: ca.SX) -> ca.SX:
    """Cross-product matrix: ``skew(a) @ b == a x b``."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def rot_rpy(rpy: ca.SX) -> ca.SX:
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


def jacobi_eig_min(g: ca.SX, sweeps: int) -> ca.SX:
    """Smallest eigenvalue of a symmetric matrix by ``sweeps`` cyclic Jacobi sweeps.

    Each rotation zeroes one off-diagonal pair (Rutishauser's stable formulas);
    convergence is quadratic, so a handful of sweeps reaches machine precision
    for the small matrices a controller inverts. Skipped rotations (an already
    zero pair) are branch-free selects.
    """
    n = g.shape[0]
    a = sym_entries(g)
    for _ in range(sweeps):
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p][q]
                theta = (a[q][q] - a[p][p]) / ca.if_else(apq == 0, 1, 2 * apq)
                t = ca.sign(theta) / (ca.fabs(theta) + ca.sqrt(theta * theta + 1))
                t = ca.if_else(theta == 0, 1, t)
                t = ca.if_else(apq == 0, 0, t)
                c = 1 / ca.sqrt(t * t + 1)
                s = t * c
                app = a[p][p] - t * apq
                aqq = a[q][q] + t * apq
                for k in range(n):
                    if k in (p, q):
                        continue
                    akp, akq = a[k][p], a[k][q]
                    a[k][p] = a[p][k] = c * akp - s * akq
                    a[k][q] = a[q][k] = s * akp + c * akq
                a[p][p], a[q][q] = app, aqq
                a[p][q] = a[q][p] = ca.SX(0)
    lam = a[0][0]
    for k in range(1, n):
        lam = ca.fmin(lam, a[k][k])
    return lam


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
