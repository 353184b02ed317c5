"""Off-road rover: sideslip observer, adaptive + predictive steering and the LLT speed limiter."""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.common.spec import Controller, Inputs, ModelDef, Sampler
from models.rover import dynamics as dyn
from models.rover.params import RoverParams, load_params

NAME = "rover"

#: Controller inputs that come from the sensors and the path (see :func:`_controller`).
SENSED = ("y", "theta", "c", "c_ahead", "c_preview", "v", "omega", "delta")


def build(p: RoverParams) -> ModelDef:
    """All rover functions and the ``ctrl`` controller, built from ``p``."""
    sym = ca.SX.sym
    x3, u4, c = sym("x", 3), sym("u", 4), sym("c")
    x2, delta, v, cc = sym("x", 2), sym("delta"), sym("v"), sym("C", 2)
    a_lat, psidot = sym("a_lat"), sym("psidot")
    phi, phid, phidd = sym("phi"), sym("phid"), sym("phidd")
    y, th, c_ahead, omega = sym("y"), sym("theta"), sym("c_ahead"), sym("omega")
    alpha, delta_m, beta, llt_limit = sym("alpha", 2), sym("delta_m"), sym("beta"), sym("llt_limit")
    m1, m2, m3, started = (
        sym("m1", len(dyn.STEP1)),
        sym("m2", len(dyn.STEP2)),
        sym("m3", len(dyn.STEP3)),
        sym("started"),
    )

    yaw, a_f, a_r = dyn.yaw_dyn(p, x2, delta, v, cc[0], cc[1])
    obs = dyn.observer_step(p, y, th, c, v, omega, delta, m1, m2, m3, started)
    steer, dm_next = dyn.steer_law(p, y, th, c, c_ahead, alpha[0], alpha[1], delta_m)
    roll = dyn.RollPrediction(p)
    kappa = delta + alpha[0] - alpha[1]
    functions = [
        ca.Function("kin_ext", [x3, u4, c], [dyn.kin_ext(p, x3, u4, c)], ["x", "u", "c"], ["x_dot"]),
        ca.Function(
            "yaw_dyn", [x2, delta, v, cc], [yaw, ca.vertcat(a_f, a_r)], ["x", "delta", "v", "C"], ["x_dot", "alpha"]
        ),
        ca.Function(
            "roll_dyn", [x2, a_lat, psidot], [dyn.roll_dyn(p, x2, a_lat, psidot)], ["x", "a_lat", "psidot"], ["x_dot"]
        ),
        ca.Function(
            "llt",
            [phi, phid, phidd, a_lat],
            [dyn.llt(p, phi, phid, phidd, a_lat)],
            ["phi", "phid", "phidd", "a_lat"],
            ["llt"],
        ),
        ca.Function(
            "observer_step",
            [y, th, c, v, omega, delta, m1, m2, m3, started],
            [obs["alpha"], obs["beta"], obs["C"], obs["m1"], obs["m2"], obs["m3"]],
            ["y", "theta", "c", "v", "omega", "delta", "m1", "m2", "m3", "started"],
            ["alpha", "beta", "C", "m1_next", "m2_next", "m3_next"],
        ),
        ca.Function(
            "steer_law",
            [y, th, c, c_ahead, alpha, delta_m],
            [steer, dm_next],
            ["y", "theta", "c", "c_ahead", "alpha", "delta_m"],
            ["delta", "delta_m_next"],
        ),
        ca.Function(
            "vmax_pfc",
            [x2, phi, beta, delta, alpha, llt_limit],
            [roll.vmax(x2, phi, beta, kappa, llt_limit)],
            ["x_lin", "phi_nl", "beta", "delta", "alpha", "llt_limit"],
            ["v_max"],
        ),
    ]
    return ModelDef(
        name=NAME,
        functions=functions,
        controllers=[_controller(p, roll)],
        doc="off-road rover: mixed sideslip observer, adaptive + predictive steering, LLT speed limiter",
        samplers=_samplers(p),
    )


def _controller(p: RoverParams, roll: dyn.RollPrediction) -> Controller:
    """One period of path tracking: observer, steering law, roll prediction and the speed limit.

    Inputs: the path coordinates of the rear axle from the positioning fix (``y``, ``theta``), the
    path curvature at the closest point, ``v steer_lookahead`` ahead (``c_ahead``) and the sharpest
    one within ``v H + v^2 / (2 brake_decel)`` (``c_preview``), the measured speed, yaw rate and
    steering angle, the desired speed and the LLT limit. ``sliding`` = 1 feeds the observed sideslip
    angles to the laws (0: the classic law that assumes rolling without sliding); ``limiter`` = 1
    applies ``v = min(v_des, v_max)``. Whatever the inputs, the speed command stays in ``[0, v_cap]``
    (no reverse: the observer and the steering law assume forward motion) and the steering command
    in ``[-delta_max, delta_max]``.
    """
    sym = ca.SX.sym
    y, th, c, c_ahead, c_preview, v, omega, delta = (sym(n) for n in SENSED)
    v_des, llt_limit, sliding, limiter = sym("v_des"), sym("llt_limit"), sym("sliding"), sym("limiter")
    m1, m2, m3 = sym("obs1", len(dyn.STEP1)), sym("obs2", len(dyn.STEP2)), sym("obs3", len(dyn.STEP3))
    roll_nl, roll_lin, delta_m, started = sym("roll", 2), sym("roll_lin", 2), sym("delta_m"), sym("started")

    obs = dyn.observer_step(p, y, th, c, v, omega, delta, m1, m2, m3, started)
    a_f, a_r = sliding * obs["alpha"][0], sliding * obs["alpha"][1]
    beta = sliding * obs["beta"]
    steer, dm_next = dyn.steer_law(p, y, th, c, c_ahead, a_f, a_r, delta_m)
    # roll: the non-linear model driven by the measured motion, the linear one for the prediction
    a_lat = v * (omega + sliding * obs["beta_dot"]) * ca.cos(beta)
    roll_next = dyn.roll_integrate(p, roll_nl, a_lat, omega)
    phidd = dyn.roll_dyn(p, roll_next, a_lat, omega)[1]
    llt_est = dyn.llt(p, roll_next[0], roll_next[1], phidd, a_lat)
    # the roll PFC's steering: the present one, or the path's sharpest curvature within braking
    # distance when that asks for more (the speed must come down before the curve, not in it)
    kappa_now = delta + a_f - a_r
    kappa_path = p.L * c_preview
    kappa = ca.if_else(ca.fabs(kappa_path) > ca.fabs(kappa_now), kappa_path, kappa_now)
    v_max = roll.vmax(roll_lin, roll_next[0], beta, kappa, llt_limit)
    # no reverse (the observer and the steering law assume forward motion), never above the top speed
    v_cmd = dyn.clip(ca.if_else(limiter, ca.fmin(v_des, v_max), v_des), 0.0, p.v_cap)
    lin_next = roll.propagate(roll_lin, beta, kappa_now, v**2)
    inputs = dict(zip(SENSED, (y, th, c, c_ahead, c_preview, v, omega, delta), strict=True))
    inputs |= {"v_des": v_des, "llt_limit": llt_limit, "sliding": sliding, "limiter": limiter}
    inputs |= {"obs1": m1, "obs2": m2, "obs3": m3, "roll": roll_nl, "roll_lin": roll_lin}
    inputs |= {"delta_m": delta_m, "started": started}
    outputs: dict[str, ca.SX | ca.DM] = {
        "delta_cmd": steer,
        "v_cmd": v_cmd,
        "v_max": v_max,
        "alpha": obs["alpha"],
        "beta": obs["beta"],
    }
    outputs |= {"C": obs["C"], "phi": roll_next[0], "llt": llt_est}
    outputs |= {"obs1_next": obs["m1"], "obs2_next": obs["m2"], "obs3_next": obs["m3"], "roll_next": roll_next}
    outputs |= {"roll_lin_next": lin_next, "delta_m_next": dm_next, "started_next": ca.DM(1.0)}
    f = ca.Function("ctrl", list(inputs.values()), list(outputs.values()), list(inputs), list(outputs))
    initial = {
        "obs1": [0.0] * len(dyn.STEP1),
        "obs2": [0.0, 0.0, 0.0, 0.0, p.C_init, p.C_init],
        "obs3": [0.0] * len(dyn.STEP3),
        "roll": [0.0, 0.0],
        "roll_lin": [0.0, 0.0],
        "delta_m": [0.0],
        "started": [0.0],
    }
    return Controller(
        name="ctrl",
        function=f,
        memory={k: f"{k}_next" for k in initial},
        initial=initial,
        safe_output={
            "delta_cmd": 0.0,
            "v_cmd": 0.0,
            "v_max": 0.0,
            "alpha": 0.0,
            "beta": 0.0,
            "C": 0.0,
            "phi": 0.0,
            "llt": 0.0,
        },
        sample=_sample_step(p),
    )


def _sample_step(p: RoverParams) -> Sampler:
    """Step inputs of a robot near a path: curving, a little off it, sliding a few degrees."""

    def sample(rng: np.random.Generator) -> Inputs:
        c = rng.uniform(-0.2, 0.2)
        v = rng.uniform(1.0, 6.0)
        return {
            "y": rng.normal(0.0, 0.3),
            "theta": rng.normal(0.0, 0.1),
            "c": c,
            "c_ahead": c + rng.normal(0.0, 0.05),
            "c_preview": c + rng.normal(0.0, 0.05),
            "v": v,
            "omega": v * c + rng.normal(0.0, 0.05),
            "delta": np.arctan(p.L * c) + rng.normal(0.0, 0.03),
            "v_des": rng.uniform(2.0, 6.0),
            "llt_limit": rng.uniform(0.2, 0.5),
            "sliding": float(rng.integers(0, 2)),
            "limiter": float(rng.integers(0, 2)),
        }

    return sample


def _memory_sample(p: RoverParams, rng: np.random.Generator) -> Inputs:
    """A running controller's memory: a converged-looking observer, a small roll."""
    return {
        "obs1": np.array([rng.normal(0, 0.3), rng.normal(0, 0.1), *rng.uniform(-0.05, 0.05, 2)]),
        "obs2": np.array([rng.normal(0, 0.5), rng.uniform(-0.05, 0.05), rng.normal(0, 0.5), rng.uniform(-0.05, 0.05),
                          *rng.uniform(p.C_min, p.C_max, 2)]),
        "obs3": np.array([rng.normal(0, 0.5), rng.uniform(-0.05, 0.05)]),
        "roll": rng.normal(0, 0.03, 2),
        "roll_lin": rng.normal(0, 0.03, 2),
        "delta_m": np.array([rng.uniform(-0.3, 0.3)]),
        "started": np.array([float(rng.integers(0, 2))]),
    }  # fmt: skip


def _samplers(p: RoverParams) -> dict[str, Sampler]:
    """Realistic inputs per function (the generated-vs-CasADi checks draw from these)."""
    step = _sample_step(p)

    def ctrl(rng: np.random.Generator) -> Inputs:
        return step(rng) | _memory_sample(p, rng)

    def kin(rng: np.random.Generator) -> Inputs:
        return {
            "x": np.array([rng.uniform(0, 100), rng.normal(0, 0.5), rng.normal(0, 0.2)]),
            "u": np.array([rng.uniform(0.5, 6), rng.uniform(-0.35, 0.35), *rng.uniform(-0.1, 0.1, 2)]),
            "c": rng.uniform(-0.3, 0.3),
        }

    def yaw(rng: np.random.Generator) -> Inputs:
        return {
            "x": np.array([rng.uniform(-1.5, 1.5), rng.uniform(-0.1, 0.1)]),
            "delta": rng.uniform(-0.35, 0.35),
            "v": rng.uniform(0.5, 7),
            "C": rng.uniform(p.C_min, p.C_max, 2),
        }

    def observer(rng: np.random.Generator) -> Inputs:
        x, mem = step(rng), _memory_sample(p, rng)
        keep = ("y", "theta", "c", "v", "omega", "delta")
        return {k: x[k] for k in keep} | {
            "m1": mem["obs1"],
            "m2": mem["obs2"],
            "m3": mem["obs3"],
            "started": mem["started"],
        }

    def steer(rng: np.random.Generator) -> Inputs:
        x = step(rng)
        return {k: x[k] for k in ("y", "theta", "c", "c_ahead")} | {
            "alpha": rng.uniform(-0.1, 0.1, 2),
            "delta_m": rng.uniform(-0.3, 0.3),
        }

    def vmax(rng: np.random.Generator) -> Inputs:
        return {
            "x_lin": rng.normal(0, 0.03, 2),
            "phi_nl": rng.normal(0, 0.03),
            "beta": rng.uniform(-0.1, 0.1),
            "delta": rng.uniform(-0.35, 0.35),
            "alpha": rng.uniform(-0.1, 0.1, 2),
            "llt_limit": rng.uniform(0.2, 0.5),
        }

    return {
        "ctrl": ctrl,
        "kin_ext": kin,
        "yaw_dyn": yaw,
        "observer_step": observer,
        "steer_law": steer,
        "vmax_pfc": vmax,
    }


def load() -> ModelDef:
    """Build from ``params.toml`` beside this file."""
    return build(load_params())
