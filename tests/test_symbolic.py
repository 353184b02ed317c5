"""Symbolic checks: sympy closed form of the leg Jacobian (paper eq. 19), finite differences, slip law."""

from __future__ import annotations

import casadi as ca
import numpy as np
import sympy as sp

from models.common.linalg import rot_rpy
from models.sixtrack.params import load_params
from tests.conftest import assert_close

P = load_params()


T1, T2 = sp.symbols("t1 t2")
R0B = sp.Matrix([[1, 0, 0], [0, 0, 1], [0, -1, 0]])


def closed_form_symbolic() -> sp.Matrix:
    """Eq. 19 in the body frame, written by hand: C0's x and y rows mapped through R0B."""
    L, T, d = sp.Float(P.L), sp.Float(P.T), sp.Float(P.delta)
    s1, c1 = sp.sin(T1), sp.cos(T1)
    s12, c12 = sp.sin(T1 + T2 + d), sp.cos(T1 + T2 + d)
    j0 = sp.Matrix([[-L * s1 - T / 2 * s12, -T / 2 * s12], [L * c1 + T / 2 * c12, T / 2 * c12], [0, 0]])
    return R0B * j0


def closed_form_leg_jacobian(leg: int):
    """Numeric closed form (the same for every leg: mounts and the lateral offset are constants)."""
    return sp.lambdify((T1, T2), closed_form_symbolic(), "numpy")


def test_leg_jacobian_equals_sympy_closed_form(sixtrack):
    f = sixtrack.function("leg_jacobians")
    rng = np.random.default_rng(1)
    forms = [closed_form_leg_jacobian(i + 1) for i in range(6)]
    for _ in range(100):
        theta = rng.uniform(-np.pi, np.pi, 12)
        J = np.array(f(theta))
        for i in range(6):
            ref = np.array(forms[i](theta[2 * i], theta[2 * i + 1]), dtype=float)
            assert_close(J[3 * i : 3 * i + 3], ref, atol=1e-12, what=f"leg {i + 1}")


def test_sympy_derivation_of_end_point_matches_dh_chain():
    """Differentiate the D-H position symbolically and compare with the hand-written eq. 19."""
    t1, t2 = T1, T2
    L, T, d, D = (sp.Float(v) for v in (P.L, P.T, P.delta, P.D))

    def dh(theta, dd, a):
        return sp.Matrix(
            [
                [sp.cos(theta), -sp.sin(theta), 0, a * sp.cos(theta)],
                [sp.sin(theta), sp.cos(theta), 0, a * sp.sin(theta)],
                [0, 0, 1, dd],
                [0, 0, 0, 1],
            ]
        )

    T30 = dh(t1, D, L) * dh(t2 + d, 0, T / 2)
    p0 = T30[:3, 3]
    diff = sp.simplify(sp.expand_trig((R0B * p0).jacobian([t1, t2]) - closed_form_symbolic()))
    assert diff == sp.zeros(3, 2)


def test_jacobians_equal_central_differences(sixtrack):
    fk = sixtrack.function("end_points_body")
    jl = sixtrack.function("leg_jacobians")
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(50):
        theta = rng.uniform(-np.pi, np.pi, 12)
        J = np.array(jl(theta))
        for i in range(6):
            for k in range(2):
                dt = np.zeros(12)
                dt[2 * i + k] = h
                fd = (np.array(fk(theta + dt)) - np.array(fk(theta - dt))).ravel() / (2 * h)
                assert_close(J[3 * i : 3 * i + 3, k], fd[3 * i : 3 * i + 3], atol=1e-8, what=f"leg {i + 1} col {k}")
                others = np.delete(fd.reshape(6, 3), i, axis=0)
                assert_close(others, 0 * others, atol=1e-8, what="other legs must not move")


def test_system_jacobian_equals_finite_difference_of_body_motion(sixtrack):
    """Drive u for a short time with the skid-steer body model (body-frame twist) and difference."""
    jac = sixtrack.function("jac_system")
    fk = sixtrack.function("end_points_body")
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(20):
        theta = rng.uniform(-1.5, 1.5, 12)
        rpy = rng.uniform(-0.4, 0.4, 3)
        rho = rng.uniform(-0.3, 0.3, 2)
        rot = np.array(ca.DM(rot_rpy(ca.DM(rpy))))
        J = np.array(jac(theta, rpy, rho))
        for k in range(14):
            u = np.zeros(14)
            u[k] = 1.0
            vc = (u[0] * (1 - rho[0]) + u[1] * (1 - rho[1])) / 2
            wz = (u[0] * (1 - rho[0]) - u[1] * (1 - rho[1])) / P.B
            dth = u[2:]

            def pts(s, vc=vc, wz=wz, dth=dth, theta=theta, rot=rot):
                # the body-frame twist applied for a tiny time s: translate along x_B, yaw about z_B
                c, si = np.cos(wz * s), np.sin(wz * s)
                rz = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]])
                pos = rot @ np.array([vc * s, 0, 0])
                body = np.array(fk(theta + dth * s)).reshape(6, 3)
                return (pos + body @ (rot @ rz).T).ravel()

            fd = (pts(h) - pts(-h)) / (2 * h)
            assert_close(J[:, k], fd, atol=1e-7, what=f"column {k}")


def test_zero_slip_is_the_ideal_differential_drive(sixtrack):
    jac = sixtrack.function("jac_system")
    theta = np.random.default_rng(4).uniform(-1, 1, 12)
    J = np.array(jac(theta, [0, 0, 0.7], [0, 0]))
    pts = np.array(sixtrack.function("end_points_body")(theta)).reshape(6, 3)
    yaw = 0.7
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0])
    for i in range(6):
        r = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]) @ pts[i]
        turn = np.cross([0, 0, 1], r) / P.B
        assert_close(J[3 * i : 3 * i + 3, 0], fwd / 2 + turn, atol=1e-12, what="vr column")
        assert_close(J[3 * i : 3 * i + 3, 1], fwd / 2 - turn, atol=1e-12, what="vl column")


def test_slip_law_signs_and_limits(sixtrack):
    f = sixtrack.function("slip_ratios")
    assert_close(np.array(f([1.0, 1.0])).ravel(), [0, 0], atol=0, what="straight line: no slip")
    rho = np.array(f([1.2, 0.8])).ravel()
    expect = ((1.2 - 0.8) / 2.0) ** P.slip_n
    assert_close(rho, [expect, -expect], atol=1e-15, what="right track outer")
    rho = np.array(f([0.8, 1.2])).ravel()
    assert_close(rho, [-expect, expect], atol=1e-15, what="left track outer")
    rho = np.array(f([1.0, -0.5])).ravel()  # counter-rotating: sign flipped, bounded by rho_max
    assert rho[0] == -P.rho_max and rho[1] == P.rho_max
