"""Six-track robot: kinematics, slip-aware system Jacobian and the unified traversal controller."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from models.common.linalg import rot_rpy
from models.common.spec import Controller, ModelDef
from models.sixtrack import kinematics as kin
from models.sixtrack.params import N_LEGS, SixTrackParams, load_params

NAME = "sixtrack"


def build(p: SixTrackParams) -> ModelDef:
    """All six-track functions and the ``ctrl`` controller, built from ``p``."""
    theta = ca.SX.sym("theta", 2 * N_LEGS)
    rpy = ca.SX.sym("rpy", 3)
    rho = ca.SX.sym("rho", 2)
    jt = ca.SX.sym("Jt", 3 * N_LEGS, kin.N_ACTIVE)
    eps = ca.SX.sym("eps")
    lam = ca.SX.sym("lambda_max")
    v = ca.SX.sym("v", 2)

    jac = kin.jac_system(p, theta, rpy, rho)
    jt_split, d_split = kin.split(jac)
    sig = kin.sigma_min(p, jt)
    pinv = kin.dls_solve(jt, kin.damping(sig, eps, lam), ca.SX.eye(3 * N_LEGS))

    functions = [
        ca.Function("end_points_body", [theta], [kin.end_points(p, theta)], ["theta"], ["p"]),
        ca.Function("leg_jacobians", [theta], [kin.leg_jacobians(p, theta)], ["theta"], ["J"]),
        ca.Function("slip_ratios", [v], [kin.slip_ratios(p, v)], ["v"], ["rho"]),
        ca.Function("jac_system", [theta, rpy, rho], [jac], ["theta", "rpy", "rho"], ["J"]),
        ca.Function("jac_split", [theta, rpy, rho], [jt_split, d_split], ["theta", "rpy", "rho"], ["Jt", "D"]),
        ca.Function("sigma_min_est", [jt], [sig], ["Jt"], ["s"]),
        ca.Function("dls_pinv", [jt, eps, lam], [pinv], ["Jt", "eps", "lambda_max"], ["Jp"]),
    ]
    return ModelDef(
        name=NAME,
        functions=functions,
        controllers=[_controller(p)],
        doc="six-track robot: unified differential-kinematics traversal controller with slip compensation",
    )


def _controller(p: SixTrackParams) -> Controller:
    """Control law u~ = J~+ (Pd' - D u_bar + K e) with adaptive damping and slip from the last command."""
    pos = ca.SX.sym("pos", 3)
    rpy = ca.SX.sym("rpy", 3)
    theta = ca.SX.sym("theta", 2 * N_LEGS)
    dtheta_p = ca.SX.sym("dtheta_p", N_LEGS)
    pd = ca.SX.sym("pd", 3 * N_LEGS)
    pd_dot = ca.SX.sym("pd_dot", 3 * N_LEGS)
    u_prev = ca.SX.sym("u_prev", kin.N_ACTIVE)

    rho = kin.slip_ratios(p, u_prev[0:2])
    jt, d = kin.split(kin.jac_system(p, theta, rpy, rho))
    rot = rot_rpy(rpy)
    pts = kin.end_points(p, theta)
    actual = ca.vertcat(*(pos + ca.mtimes(rot, pts[3 * i : 3 * i + 3]) for i in range(N_LEGS)))
    err = pd - actual
    sig = kin.sigma_min(p, jt)
    eta2 = kin.damping(sig, p.eps, p.lambda_max)
    u = kin.dls_solve(jt, eta2, pd_dot - ca.mtimes(d, dtheta_p) + p.K * err)
    err_norm = ca.vertcat(*(ca.norm_2(err[3 * i : 3 * i + 3]) for i in range(N_LEGS)))
    f = ca.Function(
        "ctrl",
        [pos, rpy, theta, dtheta_p, pd, pd_dot, u_prev],
        [u, rho, sig, eta2, err_norm, u],
        ["pos", "rpy", "theta", "dtheta_p", "pd", "pd_dot", "u_prev"],
        ["u", "rho", "sigma_min", "eta2", "err_norm", "u_prev_next"],
    )
    return Controller(
        name="ctrl",
        function=f,
        memory={"u_prev": "u_prev_next"},
        initial={"u_prev": [0.0] * kin.N_ACTIVE},
        safe_output={"u": 0.0, "rho": 0.0, "sigma_min": 0.0, "eta2": 0.0, "err_norm": 0.0},
        sample=_sampler(p),
    )


#: A driving pose: cantilevers pointing forward-down (front, centre) and backward-down (rear).
NOMINAL_THETA = np.array([0.35, -0.5, 0.35, -0.5, 0.35, -0.5, 0.35, -0.5, 2.8, 0.5, 2.8, 0.5])


def _sampler(p: SixTrackParams) -> Callable[[np.random.Generator], dict[str, np.ndarray]]:
    """Draws controller inputs near a driving pose, desired points a few centimetres off the actual ones."""
    theta_sym = ca.SX.sym("theta", 2 * N_LEGS)
    fk = ca.Function("fk", [theta_sym], [kin.end_points(p, theta_sym)])  # built once, called per draw

    def sample(rng: np.random.Generator) -> dict[str, np.ndarray]:
        theta = NOMINAL_THETA + rng.uniform(-0.3, 0.3, 2 * N_LEGS)
        rpy = rng.uniform(-0.2, 0.2, 3)
        pos = rng.normal(0.0, 0.5, 3)
        rot = np.array(ca.DM(rot_rpy(ca.DM(rpy))))
        actual = (pos + np.array(fk(theta)).reshape(N_LEGS, 3) @ rot.T).ravel()
        return {
            "pos": pos,
            "rpy": rpy,
            "theta": theta,
            "dtheta_p": rng.uniform(-0.2, 0.2, N_LEGS),
            "pd": actual + rng.normal(0.0, 0.05, 3 * N_LEGS),
            "pd_dot": rng.normal(0.0, 0.2, 3 * N_LEGS),
        }

    return sample


def load() -> ModelDef:
    """Build from ``params.toml`` beside this file."""
    return build(load_params())
