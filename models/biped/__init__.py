"""The biped: URDF dynamics (as any URDF model) plus the whole-body QP's data, generated together."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np

from base.contract import QP_PARTS, Const, Header, Table
from models.biped import tick
from models.biped.ik import DT, IK, IKParams
from models.biped.step import StepAdjuster, StepParams
from models.biped.wbc import FEET, N_REF, WBC, WBCParams, ref_slices
from models.common.params import ParamError, fraction, num, read_toml, reject_unknown
from models.common.spec import Inputs, ModelDef, Probe, TargetTick
from models.common.urdf import parse
from models.common.urdf_model import URDF_FILE, build, read_settings, select_frames

NAME = "biped"
HERE = Path(__file__).resolve().parent
PARAMS_FILE = HERE / "params.toml"

GAINS = ("com_z_kp", "com_z_kd", "torso_kp", "torso_kd", "swing_kp", "swing_kd", "stance_kd")
WEIGHTS = ("com", "torso", "swing", "stance", "cop", "weight_share", "qdd", "rho", "torque_rate")


def read_params(path: Path = PARAMS_FILE) -> tuple[WBCParams, IKParams, StepParams]:
    """The controllers' constants from one ``params.toml``, so a key none of them reads is an error."""
    t = read_toml(path)
    wbc = WBCParams(
        mu=num(t, "contact", "mu", positive=True),
        z_com=num(t, "dcm", "z_com", positive=True),
        k_dcm=num(t, "dcm", "k_dcm", positive=True),
        gains={k: num(t, "gains", k, positive=True) for k in GAINS},
        weights={k: num(t, "weights", k, positive=True) for k in WEIGHTS},
        decay=fraction(t, "fallback", "decay"),
        damping=num(t, "fallback", "damping", positive=True),
    )
    ik = IKParams(
        gain=num(t, "ik", "gain", positive=True),
        weights={k: num(t, "ik", k, positive=True) for k in ("com", "torso", "feet", "reg")},
        servo={k: num(t, "servo", k, positive=True) for k in ("kp", "kd")},
    )
    step = StepParams(**{f.name: num(t, "step", f.name, positive=True) for f in fields(StepParams)})
    reject_unknown(t)
    if not (step.width_min < step.width_max and step.t_min < step.t_max):
        raise ParamError(
            "params.toml: [step] needs width_min < width_max and t_min < t_max, got "
            f"{step.width_min} / {step.width_max} and {step.t_min} / {step.t_max}"
        )
    if ik.gain * DT >= 1.0:
        raise ParamError(
            f"params.toml: [ik] gain * DT = {ik.gain * DT:g} must be < 1 "
            f"(DT = {DT} s: the IK's velocity over one tick would overshoot its target)"
        )
    return wbc, ik, step


def load_step_params(path: Path = PARAMS_FILE) -> StepParams:
    return read_params(path)[2]


def load_ik_params(path: Path = PARAMS_FILE) -> IKParams:
    return read_params(path)[1]


def load_params(path: Path = PARAMS_FILE) -> WBCParams:
    return read_params(path)[0]


def standing_q() -> np.ndarray:
    """A standing pose with bent knees (the sampler's centre and the simulation's start)."""
    q = np.zeros(19)
    q[2], q[6] = 0.93, 1.0
    for leg in (0, 6):  # hip yaw, roll, pitch, knee, ankle pitch, roll
        q[7 + leg + 2], q[7 + leg + 3], q[7 + leg + 4] = -0.35, 0.7, -0.35
    return q


def _wbc_sample(rng: np.random.Generator) -> Inputs:
    q = standing_q()
    q[7:] += rng.normal(scale=0.1, size=12)
    q[3:7] += rng.normal(scale=0.05, size=4)
    q[3:7] /= np.linalg.norm(q[3:7])
    ref = np.zeros(N_REF)
    s = ref_slices()
    ref[s["com"]] = [0.0, 0.0, 0.95]
    ref[s["contact"]] = [(1, 1), (1, 0), (0, 1)][rng.integers(0, 3)]  # walking: never both feet off
    ref[s["share"]] = rng.uniform()
    for k, foot in enumerate(FEET):
        ref[s[f"{foot}_foot"]][0:3] = [0.0, 0.1 - 0.2 * k, 0.075 + rng.uniform(0, 0.05)]
    return {"q": q, "v": rng.normal(scale=0.3, size=18), "ref": ref, "tau_prev": rng.normal(scale=20, size=12)}


def tick_ports() -> tick.TickPorts:
    """The C tick's ports for the model as its folder declares it (URDF and ``params.toml``)."""
    return tick.ports(WBC(parse(HERE / URDF_FILE), load_params()))


PARAMS_HEADER = "biped_wbc_params.h"


def _params_header(wbc: WBC) -> Header:
    """The constants the tick's fallback reads from ``params.toml`` and the URDF's effort limits."""
    p = wbc.p
    return Header(
        PARAMS_HEADER,
        "The tick's fallback constants (models/biped/params.toml) and the joints' effort limits (model.urdf).",
        prefix="biped",
        literal="BIPED_LIT",
        includes=("biped_real.h",),
        consts=(
            Const("BIPED_WBC_DECAY", float(p.decay), "the fallback torques' decay per tick"),
            Const("BIPED_WBC_DAMPING", float(p.damping), "the fallback's joint damping, N m s/rad"),
        ),
        tables=(Table("biped_wbc_tau_max", tuple(float(t) for t in wbc.tau_max), "effort limits, N m"),),
    )


def _c_files() -> dict[str, str]:
    """The control tick's hand-written C (``c/``)."""
    return {f.name: f.read_text() for f in sorted((HERE / "c").glob("*.[ch]"))}


def _ik_sample(rng: np.random.Generator) -> Inputs:
    w = _wbc_sample(rng)
    return {"q_d": w["q"], "ref": w["ref"]}


def _integrate_sample(rng: np.random.Generator) -> Inputs:
    w = _wbc_sample(rng)
    return {"q": w["q"], "v": w["v"]}


def _step_sample(rng: np.random.Generator) -> Inputs:
    """A single support of the walk, left foot in stance, with the DCM pushed off its plan."""
    stance = np.array([rng.uniform(0.0, 1.0), 0.1])
    return {
        "dcm": stance + np.array([0.1, -0.05]) + rng.normal(scale=0.08, size=2),
        "stance": stance,
        "swing": stance + np.array([-0.3, -0.2]) + rng.normal(scale=0.05, size=2),
        "u_nom": stance + np.array([0.3, -0.2]),
        "b_nom": np.array([-0.03, 0.06]) + rng.normal(scale=0.01, size=2),
        "t_nom": rng.uniform(0.2, 0.96),
        "elapsed": rng.uniform(0.0, 0.9),
        "side": -1.0,
        "psi": rng.normal(scale=0.2),
    }


def load() -> ModelDef:
    tree = parse(HERE / URDF_FILE)
    settings = read_settings(HERE)
    base = build(NAME, tree, select_frames(settings, tree), settings.functions)
    wbc_params, ik_params, step_params = read_params()
    controller = WBC(tree, wbc_params)
    ports = tick.ports(controller)
    wbc = controller.function()
    ik = IK(tree, ik_params).functions()
    step = StepAdjuster(wbc_params.omega, step_params).function()
    return ModelDef(
        name=NAME,
        functions=[*base.functions, wbc, *ik, step],
        controllers=[],
        doc=base.doc + "; the whole-body QP's data (wbc_qp), the IK QP's (ik_qp), integrate, joint_servo, step_adjust",
        coordinates=base.coordinates,
        samplers={
            **base.samplers,
            "wbc_qp": _wbc_sample,
            "ik_qp": _ik_sample,
            "integrate": _integrate_sample,
            "step_adjust": _step_sample,
        },
        c_files=_c_files(),
        headers=[_params_header(controller), ports.header()],
        runtime_parts=("rg_qp",),
        target_tick=TargetTick(
            in_type="biped_wbc_qp_in",
            out_type=ports.wbc_out.name,
            step="biped_wbc_step",
            reset="biped_wbc_reset",
            inputs=[("q", ports.nq), ("v", ports.nv), ("ref", N_REF), ("tau_prev", ports.nj)],
            outputs=[("tau", ports.nj)],
            sample=_wbc_sample,
            header="biped_wbc.h",
            probe=Probe(
                "wbc_qp",
                "biped_wbc_qp() (the QP's data: dynamics, Jacobians, costs and constraints)",
                rest="rg_qp_solve and the torques from its solution",
            ),
            counters=("qp_iterations",),
            parts=tuple(
                (f"rg_qp {name.lower()}", f"biped_wbc_qp_part_cycles(RG_QP_PART_{name})") for name, _ in QP_PARTS
            ),
        ),
    )
