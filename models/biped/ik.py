"""The biped's IK QP (planned joint angles and rates) and the joint servo law.

IK, at the velocity level on the planned configuration ``q_d`` (not the measured one): variables the
generalised velocities ``v_d`` (18);

    minimise  sum_i w_i |J_i(q_d) v_d - (xdot_i + k (x_i - x_i(q_d)))|^2 + eps |v_d|^2
    subject to  lower <= q_d,joints + dt v_d,joints <= upper,

for the CoM, the torso's orientation (upright) and both feet's poses, the references those of the
whole-body QP; ``integrate`` then moves ``q_d`` along ``v_d`` for one tick. The joint servo law is
``tau = tau_d + Kp (q_d - q) + Kd (v_d - v)`` per joint, within the torque limits (the paper's
current law with the torque loop closed: under torque control the motor delivers what it is asked).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from base.errors import BadValueError
from models.biped.wbc import FEET, N_REF, ref_slices, rot_error
from models.common.linalg import Sym
from models.common.rbd import TreeDynamics, quat_matrix
from models.common.urdf_tree import Tree

DT = 1e-3


@dataclass(frozen=True)
class IKParams:
    gain: float
    weights: dict[str, float]
    servo: dict[str, float]


class IK:
    def __init__(self, tree: Tree, p: IKParams) -> None:
        self.fb = TreeDynamics(tree)
        self.p = p
        missing = [j.name for j in tree.moving if j.lower is None or j.upper is None]
        if missing:
            raise BadValueError(f"the IK needs position limits on every joint; missing on {', '.join(missing)}")
        self.lower = np.array([j.lower for j in tree.moving], dtype=float)
        self.tau_max = np.array([j.effort for j in tree.moving], dtype=float)
        self.upper = np.array([j.upper for j in tree.moving], dtype=float)

    def functions(self) -> list[ca.Function]:
        fb, p = self.fb, self.p
        nv, nj = fb.nv, fb.nj
        q, v = ca.SX.sym("q_d", fb.nq), ca.SX.sym("v", nv)
        ref = ca.SX.sym("ref", N_REF)
        r = {k: ref[s] for k, s in ref_slices().items()}
        frames, (com, _, _) = fb.motions(q, v, ["torso", *(f"{f}_foot" for f in FEET)])
        jacs = fb.frame_jacobians(q, ["torso", *(f"{f}_foot" for f in FEET)])

        k, w = p.gain, p.weights
        rows: list[Sym] = []
        rhs: list[Sym] = []

        def task(weight: float, a: Sym, b: Sym) -> None:
            rows.append(np.sqrt(weight) * a)
            rhs.append(np.sqrt(weight) * b)

        task(w["com"], fb.com_jacobian(q), r["com_vel"] + k * (r["com"] - com))
        _, rot_t, _, _ = frames["torso"]
        task(w["torso"], jacs["torso"][3:6, :], -k * rot_error(rot_t))
        for foot in FEET:
            pos, rot, _, _ = frames[f"{foot}_foot"]
            fr = r[f"{foot}_foot"]
            task(w["feet"], jacs[f"{foot}_foot"], ca.vertcat(fr[3:6] + k * (fr[0:3] - pos), -k * rot_error(rot)))
        task(w["reg"], ca.SX.eye(nv), ca.SX.zeros(nv))
        a_all, b_all = ca.vertcat(*rows), ca.vertcat(*rhs)
        select = ca.horzcat(ca.DM.zeros(nj, 6), ca.DM.eye(nj))
        qj = q[7:]
        ik = ca.Function(
            "ik_qp",
            [q, ref],
            [
                ca.mtimes(a_all.T, a_all),
                -ca.mtimes(a_all.T, b_all),
                select,
                (self.lower - qj) / DT,
                (self.upper - qj) / DT,
            ],
            ["q_d", "ref"],
            ["H", "g", "A", "lo", "hi"],
        )
        # one tick along v (base velocities in the base frame): position by R v, orientation by exp(w dt)
        qi, vi = ca.SX.sym("q", fb.nq), ca.SX.sym("v", nv)
        rot = quat_matrix(qi[3:7])
        quat = qi[3:7] / ca.norm_2(qi[3:7])
        half = 0.5 * DT * vi[3:6]
        angle = ca.norm_2(half)
        sinc = ca.if_else(angle > 1e-9, ca.sin(angle) / (angle + 1e-30), 1 - angle**2 / 6)
        dq = ca.vertcat(sinc * half, ca.cos(angle))  # (x, y, z, w) of the rotation over the tick
        x1, y1, z1, w1 = (quat[i] for i in range(4))
        x2, y2, z2, w2 = (dq[i] for i in range(4))
        prod = ca.vertcat(
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        )
        q_next = ca.vertcat(qi[0:3] + DT * ca.mtimes(rot, vi[0:3]), prod, qi[7:] + DT * vi[6:])
        integrate = ca.Function("integrate", [qi, vi], [q_next], ["q", "v"], ["q_next"])
        # the joint servo law (force control; position control is the simulator's stiff position servo)
        qj_, vj_, qd_, vd_, td_ = (ca.SX.sym(n, nj) for n in ("q", "v", "q_d", "v_d", "tau_d"))
        law = p.servo["kp"] * (qd_ - qj_) + p.servo["kd"] * (vd_ - vj_) + td_
        servo = ca.Function(
            "joint_servo",
            [qj_, vj_, qd_, vd_, td_],
            [ca.fmin(ca.fmax(law, -self.tau_max), self.tau_max)],
            ["q", "v", "q_d", "v_d", "tau_d"],
            ["tau"],
        )
        return [ik, integrate, servo]
