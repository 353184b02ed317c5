"""The whole-body inverse-dynamics QP of the biped, assembled symbolically.

Variables ``x = [dv (18), rho (32)]``: the generalised accelerations and, per sole corner, the
coefficients of the four edges of its friction pyramid (corner force ``f = FORCE_UNIT U rho_c``,
``rho >= 0``).
The joint torques are eliminated with the actuated rows of the dynamics,
``tau = M_a dv + b_a - (J_c^T U rho)_a = T x + t0``; the six base rows stay as equalities:

    minimise 1/2 x'Hx + g'x  subject to  lo <= A x <= hi,
    A = [base dynamics (6, equal); torques (12, within the limits); rho (32, >= 0, = 0 off contact)].

Costs (weights in ``params.toml``): CoM acceleration from the DCM law (P feedback on the DCM error,
horizontal) and a PD on height; torso orientation PD; swing-foot pose PD or stance-foot zero
acceleration, chosen per foot by its contact flag; CoP at the sole centre; the weight share in
double support; regularisation of ``dv`` and ``rho``; torque rate ``|tau - tau_prev|^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from base.contract import QP_INF
from base.errors import BadValueError
from models.common.linalg import Sym
from models.common.rbd import GRAVITY, TreeDynamics
from models.common.urdf_tree import Tree

FEET = ("l", "r")
CORNERS = 4
EDGES = 4
#: Newtons per unit of rho: keeps the QP's Hessian well conditioned (forces and accelerations alike near 1).
FORCE_UNIT = 100.0

#: The packed reference vector: name -> size, in order.
REF_LAYOUT: tuple[tuple[str, int], ...] = (
    ("com", 3),
    ("com_vel", 3),
    ("com_acc", 3),
    ("dcm", 2),
    ("dcm_vel", 2),
    ("l_foot", 9),  # ankle frame position, velocity, acceleration
    ("r_foot", 9),
    ("contact", 2),  # 1 = in contact (left, right)
    ("share", 1),  # share of the weight on the left foot in double support
)
N_REF = sum(n for _, n in REF_LAYOUT)


def ref_slices() -> dict[str, slice]:
    out, k = {}, 0
    for name, n in REF_LAYOUT:
        out[name] = slice(k, k + n)
        k += n
    return out


@dataclass(frozen=True)
class WBCParams:
    mu: float
    z_com: float
    k_dcm: float
    gains: dict[str, float]
    weights: dict[str, float]
    decay: float
    damping: float


def sole_frames(foot: str) -> list[str]:
    return [f"{foot}_sole_{k}" for k in range(CORNERS)]


def cone_edges(mu: float) -> np.ndarray:
    """3 x 4: unit edge vectors of the friction pyramid around +z."""
    edges = [np.array([sx * mu, sy * mu, 1.0]) for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    return np.column_stack([e / np.linalg.norm(e) for e in edges])


def rot_error(r: Sym) -> Sym:
    """Small-angle rotation vector of ``r`` against the identity (world axes)."""
    return 0.5 * ca.vertcat(r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1])


class WBC:
    """Symbolic QP data of one control tick."""

    def __init__(self, tree: Tree, p: WBCParams) -> None:
        self.fb = TreeDynamics(tree)
        self.p = p
        self.nv = self.fb.nv
        self.nj = self.fb.nj
        self.n_rho = len(FEET) * CORNERS * EDGES
        self.n = self.nv + self.n_rho
        self.m = 6 + self.nj + self.n_rho
        limits = [j.effort for j in tree.moving]
        if any(e is None or e <= 0 for e in limits):
            raise BadValueError("every actuated joint needs a positive effort limit in the URDF")
        self.tau_max = np.array(limits, dtype=float)

    def function(self) -> ca.Function:
        fb, p, nv, nj = self.fb, self.p, self.nv, self.nj
        q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", nv)
        ref, tau_prev = ca.SX.sym("ref", N_REF), ca.SX.sym("tau_prev", nj)
        r = {k: ref[s] for k, s in ref_slices().items()}
        corners = [c for f in FEET for c in sole_frames(f)]
        feet = [f"{f}_foot" for f in FEET]
        frames, (com, com_vel, com_bias) = fb.motions(q, v, ["torso", *feet, *corners])

        def jac(twist: Sym) -> ca.SX:
            return ca.substitute(ca.jacobian(twist, v), v, ca.DM.zeros(nv))

        mass = fb.mass_matrix(q)
        bias = fb.bias_forces(q, v)
        u_cone = ca.DM(FORCE_UNIT * cone_edges(p.mu))
        # generalised contact force per unit rho: columns J_c^T U for each corner
        contact_map = ca.horzcat(*(ca.mtimes(jac(frames[c][2])[0:3, :].T, u_cone) for c in corners))  # nv x 32
        dyn = ca.horzcat(mass, -contact_map)  # dyn x + bias = [0; tau]
        t_mat, t0 = dyn[6:, :], bias[6:]

        cost_a: list[Sym] = []
        cost_b: list[Sym] = []

        def task(weight: Sym | float, a: Sym, b: Sym) -> None:
            sw = ca.sqrt(weight)
            cost_a.append(sw * a)
            cost_b.append(sw * b)

        zeros_rho = ca.SX.zeros(1, self.n_rho)
        g = p.gains
        w = p.weights
        # CoM: DCM P feedback (horizontal), PD on height
        omega = np.sqrt(GRAVITY / p.z_com)
        dcm = com[0:2] + com_vel[0:2] / omega
        dcm_dot_cmd = r["dcm_vel"] + p.k_dcm * (r["dcm"] - dcm)
        vrp_cmd = dcm - dcm_dot_cmd / omega
        acc_xy = omega**2 * (com[0:2] - vrp_cmd)
        acc_z = (
            r["com_acc"][2] + g["com_z_kp"] * (r["com"][2] - com[2]) + g["com_z_kd"] * (r["com_vel"][2] - com_vel[2])
        )
        j_com = jac(com_vel)
        task(w["com"], ca.horzcat(j_com, ca.repmat(zeros_rho, 3, 1)), ca.vertcat(acc_xy, acc_z) - com_bias)
        # torso upright
        _, rot_t, tw_t, ac_t = frames["torso"]
        j_t = jac(tw_t)[3:6, :]
        acc_t = -g["torso_kp"] * rot_error(rot_t) - g["torso_kd"] * tw_t[3:6]
        task(w["torso"], ca.horzcat(j_t, ca.repmat(zeros_rho, 3, 1)), acc_t - ac_t[3:6])
        # feet: swing PD or stance hold, by contact flag
        for k, foot in enumerate(FEET):
            pos, rot, tw, ac = frames[f"{foot}_foot"]
            fr = r[f"{foot}_foot"]
            contact = r["contact"][k]
            swing_lin = fr[6:9] + g["swing_kp"] * (fr[0:3] - pos) + g["swing_kd"] * (fr[3:6] - tw[0:3])
            swing_ang = -g["swing_kp"] * rot_error(rot) - g["swing_kd"] * tw[3:6]
            target = contact * (-g["stance_kd"] * tw) + (1 - contact) * ca.vertcat(swing_lin, swing_ang)
            weight = contact * w["stance"] + (1 - contact) * w["swing"]
            task(weight, ca.horzcat(jac(tw), ca.repmat(zeros_rho, 6, 1)), target - ac)
        # CoP at the sole centre, weight share; both linear in rho (vertical force of each edge: U[2, e])
        uz = np.asarray(u_cone)[2, :]
        fz_rows = []
        for k, foot in enumerate(FEET):
            cs = sole_frames(foot)
            centre = sum((frames[c][0] for c in cs), ca.DM.zeros(3)) / CORNERS
            row_fz = ca.SX.zeros(1, self.n)
            row_cop = ca.SX.zeros(2, self.n)
            for ci, c in enumerate(cs):
                col = nv + (k * CORNERS + ci) * EDGES
                for e in range(EDGES):
                    row_fz[0, col + e] = uz[e]
                    row_cop[:, col + e] = uz[e] * (frames[c][0][0:2] - centre[0:2])
            fz_rows.append(row_fz)
            task(w["cop"], row_cop, ca.SX.zeros(2))
        share = r["share"]
        both = r["contact"][0] * r["contact"][1]
        task(both * w["weight_share"], (1 - share) * fz_rows[0] - share * fz_rows[1], ca.SX.zeros(1))
        # regularisation and torque rate
        task(w["qdd"], ca.horzcat(ca.SX.eye(nv), ca.SX.zeros(nv, self.n_rho)), ca.SX.zeros(nv))
        select_rho = ca.horzcat(ca.SX.zeros(self.n_rho, nv), ca.SX.eye(self.n_rho))
        per_foot = CORNERS * EDGES
        # a foot off the ground has its rho held at zero by the bounds: a unit weight there changes no
        # solution but keeps the Hessian well conditioned (single precision needs it)
        for k in range(len(FEET)):
            weight = w["rho"] * FORCE_UNIT**2 * r["contact"][k] + (1 - r["contact"][k])
            rows = select_rho[k * per_foot : (k + 1) * per_foot, :]
            task(weight, rows, ca.SX.zeros(per_foot))
        task(w["torque_rate"], t_mat, tau_prev - t0)

        a_all, b_all = ca.vertcat(*cost_a), ca.vertcat(*cost_b)
        hess = ca.mtimes(a_all.T, a_all)
        grad = -ca.mtimes(a_all.T, b_all)

        # constraints: base dynamics, torque limits, cone coefficients (zero off contact)
        big = QP_INF  # rg_qp: no upper bound
        rho_hi = ca.vertcat(*(ca.if_else(r["contact"][k] > 0.5, big, 0.0) * ca.DM.ones(per_foot) for k in range(2)))
        a_con = ca.vertcat(dyn[0:6, :], t_mat, select_rho)
        lo = ca.vertcat(-bias[0:6], -self.tau_max - t0, ca.DM.zeros(self.n_rho))
        hi = ca.vertcat(-bias[0:6], self.tau_max - t0, rho_hi)
        extras = ca.vertcat(com, com_vel, dcm)
        return ca.Function(
            "wbc_qp",
            [q, v, ref, tau_prev],
            [hess, grad, a_con, lo, hi, t_mat, t0, extras],
            ["q", "v", "ref", "tau_prev"],
            ["H", "g", "A", "lo", "hi", "T", "t0", "state"],
        )
