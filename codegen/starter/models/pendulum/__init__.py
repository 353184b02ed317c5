"""A pendulum on a torque-controlled motor, and a PID position controller with gravity feed-forward.

The folder's name is the model's name (its C prefix), so a copy of this folder under another name
is a second model. Everything this file imports from roughgen is its public model API (``roughgen``).
Angles are measured from hanging straight down, positive counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from roughgen import Controller, Inputs, ModelDef, clip, params

HERE = Path(__file__).resolve().parent
NAME = HERE.name
G = 9.81


@dataclass(frozen=True)
class Params:
    m: float
    l: float
    b: float
    tau_max: float
    Kp: float
    Kd: float
    Ki: float
    i_max: float
    dt: float


def load_params(path: Path = HERE / "params.toml") -> Params:
    """``params.toml``, every value checked, unknown keys refused."""
    t = params.read_toml(path)
    p = Params(
        m=params.num(t, "pendulum", "mass_kg", positive=True),
        l=params.num(t, "pendulum", "length_m", positive=True),
        b=params.num(t, "pendulum", "damping_Nms_per_rad"),
        tau_max=params.num(t, "motor", "torque_max_Nm", positive=True),
        Kp=params.num(t, "control", "Kp_Nm_per_rad", positive=True),
        Kd=params.num(t, "control", "Kd_Nms_per_rad", positive=True),
        Ki=params.num(t, "control", "Ki_Nm_per_rad_s"),
        i_max=params.num(t, "control", "integral_max_rad_s", positive=True),
        dt=params.num(t, "control", "period_s", positive=True),
    )
    params.reject_unknown(t)
    if p.b < 0 or p.Ki < 0:
        raise params.ParamError("params.toml: damping_Nms_per_rad and Ki_Nm_per_rad_s must be >= 0")
    return p


def load() -> ModelDef:
    p = load_params()
    q, dq, tau = ca.SX.sym("q"), ca.SX.sym("dq"), ca.SX.sym("tau")
    inertia = p.m * p.l**2
    gravity = p.m * G * p.l * ca.sin(q)
    ddq = (tau - p.b * dq - gravity) / inertia
    energy = 0.5 * inertia * dq**2 + p.m * G * p.l * (1 - ca.cos(q))

    q_ref, integral = ca.SX.sym("q_ref"), ca.SX.sym("integral")
    err = q_ref - q
    integral_next = clip(integral + p.dt * err, -p.i_max, p.i_max)
    command = clip(p.Kp * err - p.Kd * dq + p.Ki * integral_next + gravity, -p.tau_max, p.tau_max)
    ctrl = ca.Function(
        "ctrl",
        [q, dq, q_ref, integral],
        [command, integral_next],
        ["q", "dq", "q_ref", "integral"],
        ["tau", "integral_next"],
    )

    def step_inputs(rng: np.random.Generator) -> Inputs:
        return {"q": rng.uniform(-np.pi, np.pi), "dq": rng.normal(scale=2.0), "q_ref": rng.uniform(-1.5, 1.5)}

    def state(rng: np.random.Generator) -> Inputs:
        return {"q": rng.uniform(-np.pi, np.pi), "dq": rng.normal(scale=2.0)}

    return ModelDef(
        name=NAME,
        functions=[
            ca.Function("dynamics", [q, dq, tau], [ddq], ["q", "dq", "tau"], ["ddq"]),
            ca.Function("energy", [q, dq], [energy], ["q", "dq"], ["E"]),
        ],
        controllers=[
            Controller(
                "ctrl",
                ctrl,
                memory={"integral": "integral_next"},
                initial={"integral": [0.0]},
                safe_output={"tau": 0.0},
                sample=step_inputs,
            )
        ],
        doc=f"a {p.m} kg pendulum on a {p.tau_max} N m motor; PID with gravity feed-forward",
        samplers={
            "dynamics": lambda rng: state(rng) | {"tau": rng.uniform(-p.tau_max, p.tau_max)},
            "energy": state,
            "ctrl": lambda rng: step_inputs(rng) | {"integral": rng.uniform(-p.i_max, p.i_max)},
        },
    )
