"""The whole-body inverse-dynamics QP of the biped, assembled symbolically.

Variables ``x = [dv (18), w_l (6), w_r (6)]``: the generalised accelerations and each sole's
contact wrench at its centre, in the foot's axes (force in units of FORCE_UNIT, moment in units of
TORQUE_UNIT). The contact model is a friction pyramid (four edges) at each sole corner; the
wrenches those corner forces can make form a polyhedral cone, written here by its faces
(``contact_faces``: ``F w <= 0``, the same set as the corner forces with non-negative edge
coefficients, so the problem has 12 force variables where the corners have 32).
The joint torques are eliminated with the actuated rows of the dynamics,
``tau = M_a dv + b_a - (J_c^T W)_a = T x + t0``; the six base rows stay as equalities:

    minimise 1/2 x'Hx + g'x  subject to  lo <= A x <= hi,
    A = [base dynamics (6, equal); torques (12, within the limits); cone faces (per foot, <= 0);
         wrenches (12, = 0 off contact, free on it)].

Costs (weights in ``params.toml``): CoM acceleration from the DCM law (P feedback on the DCM error,
horizontal) and a PD on height; torso orientation PD; swing-foot pose PD or stance-foot zero
acceleration, chosen per foot by its contact flag; CoP at the sole centre; the weight share in
double support; regularisation of ``dv`` and the wrenches; torque rate ``|tau - tau_prev|^2``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from base.contract import QP_INF
from base.errors import BadValueError
from models.common.linalg import Sym
from models.common.rbd import GRAVITY, TreeDynamics
from models.common.urdf_tree import Tree, zero_poses

FEET = ("l", "r")
CORNERS = 4
EDGES = 4
#: Newtons per unit of force and N m per unit of moment in x: keep the QP's Hessian well conditioned
#: (forces, moments and accelerations alike near 1).
FORCE_UNIT = 100.0
TORQUE_UNIT = 10.0
#: A sole's wrench (force, moment) per unit of its six variables.
WRENCH_UNIT = np.array([FORCE_UNIT] * 3 + [TORQUE_UNIT] * 3)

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

    @property
    def omega(self) -> float:
        """The linear inverted pendulum's frequency at the CoM height ``z_com`` [1/s]."""
        return float(np.sqrt(GRAVITY / self.z_com))


def sole_frames(foot: str) -> list[str]:
    return [f"{foot}_sole_{k}" for k in range(CORNERS)]


def cone_edges(mu: float) -> np.ndarray:
    """3 x 4: unit edge vectors of the friction pyramid around +z, inscribed in the friction cone with
    its faces along the sole's axes (``|f_x|, |f_y| <= mu / sqrt(2) f_z``: the corners' cones then sum to
    a wrench cone of 16 faces, where the pyramid with its edges on the axes gives 32)."""
    side = mu / np.sqrt(2.0)
    edges = [np.array([sx * side, sy * side, 1.0]) for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
    return np.column_stack([e / np.linalg.norm(e) for e in edges])


def sole_geometry(tree: Tree, foot: str) -> tuple[np.ndarray, np.ndarray]:
    """The sole's centre and its corners about it, in the foot's axes (the corner frames of the URDF)."""
    poses = zero_poses(tree)
    r_foot, p_foot = poses[f"{foot}_foot"]
    corners = np.array([r_foot.T @ (poses[c][1] - p_foot) for c in sole_frames(foot)])
    centre = corners.mean(axis=0)
    return centre, corners - centre


def wrench_generators(mu: float, corners: np.ndarray) -> np.ndarray:
    """6 x (4 corners x 4 edges): the wrench at the sole centre, (force, moment), of a unit force
    along each edge of each corner's pyramid."""
    u = cone_edges(mu)
    cols = [np.concatenate([u[:, e], np.cross(c, u[:, e])]) for c in corners for e in range(EDGES)]
    return np.column_stack(cols)


def contact_faces(gens: np.ndarray) -> np.ndarray:
    """The faces ``F w <= 0`` (unit rows, sorted) of the cone the columns of ``gens`` span (6 x k,
    pointed and of full rank): every hyperplane through five independent generators with all the
    others on one side of it."""
    dim, k = gens.shape
    unit = gens / np.linalg.norm(gens, axis=0)
    subsets = np.array(list(itertools.combinations(range(k), dim - 1)))
    _, sv, vt = np.linalg.svd(np.transpose(unit[:, subsets], (1, 2, 0)))  # each subset's rows: 5 x 6
    normals = vt[:, -1, :][sv[:, -1] > 1e-9]  # five generators that span a hyperplane
    side = normals @ unit
    rows = np.vstack([normals[np.all(side <= 1e-9, axis=1)], -normals[np.all(side >= -1e-9, axis=1)]])
    faces = np.unique(np.round(rows, 9), axis=0)
    return faces / np.linalg.norm(faces, axis=1, keepdims=True)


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
        self.n_w = 6 * len(FEET)
        self.n = self.nv + self.n_w
        geometry = [sole_geometry(tree, foot) for foot in FEET]
        self.centres = [c for c, _ in geometry]
        self.generators = [wrench_generators(p.mu, corners) for _, corners in geometry]
        self.faces = [contact_faces(gens) for gens in self.generators]
        # a sole's wrench costs what the least edge coefficients that make it cost: |least x_w| = |G^+ W|
        # (G: the wrench of a unit force along each corner edge, in newtons; W = WRENCH_UNIT x_w)
        self.least = [
            np.linalg.cholesky(np.linalg.inv(g @ g.T)).T for g in (gn / WRENCH_UNIT[:, None] for gn in self.generators)
        ]
        n_faces = sum(len(f) for f in self.faces)
        #: the QP's rows by kind, in their order: the base's dynamics, the torque limits, the cone faces
        #: of both soles, the wrenches held at zero off contact
        self.rows = {
            "dynamics": slice(0, 6),
            "torque": slice(6, 6 + self.nj),
            "faces": slice(6 + self.nj, 6 + self.nj + n_faces),
            "wrench": slice(6 + self.nj + n_faces, 6 + self.nj + n_faces + self.n_w),
        }
        self.m = self.rows["wrench"].stop
        limits = [j.effort for j in tree.moving]
        if any(e is None or e <= 0 for e in limits):
            raise BadValueError("every actuated joint needs a positive effort limit in the URDF")
        self.tau_max = np.array(limits, dtype=float)

    def function(self) -> ca.Function:
        fb, p, nv, nj = self.fb, self.p, self.nv, self.nj
        q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", nv)
        ref, tau_prev = ca.SX.sym("ref", N_REF), ca.SX.sym("tau_prev", nj)
        r = {k: ref[s] for k, s in ref_slices().items()}
        feet = [f"{f}_foot" for f in FEET]
        terms = fb.whole_body(q, v, ["torso", *feet])
        frames, jacs, mass, bias = terms.frames, terms.jacobians, terms.mass, terms.bias
        com, com_vel, com_bias = terms.com, terms.com_vel, terms.com_bias
        unit = ca.DM(np.diag(WRENCH_UNIT))
        # generalised force per unit of each sole's wrench (at its centre, in the foot's axes)
        maps = []
        for k, foot in enumerate(feet):
            _, rot, _, _ = frames[foot]
            j_foot = jacs[foot]
            arm = ca.mtimes(rot, ca.DM(self.centres[k]))  # foot origin -> sole centre, world axes
            j_centre = j_foot[0:3, :] - ca.mtimes(ca.skew(arm), j_foot[3:6, :])
            maps.append(ca.horzcat(ca.mtimes(j_centre.T, rot), ca.mtimes(j_foot[3:6, :].T, rot)))
        contact_map = ca.mtimes(ca.horzcat(*maps), ca.diagcat(unit, unit))  # nv x 12
        dyn = ca.horzcat(mass, -contact_map)  # dyn x + bias = [0; tau]
        t_mat, t0 = dyn[6:, :], bias[6:]

        cost_a: list[Sym] = []
        cost_b: list[Sym] = []

        def task(weight: Sym | float, a: Sym, b: Sym) -> None:
            sw = ca.sqrt(weight)
            cost_a.append(sw * a)
            cost_b.append(sw * b)

        zeros_w = ca.SX.zeros(1, self.n_w)
        g = p.gains
        w = p.weights
        # CoM: DCM P feedback (horizontal), PD on height
        omega = p.omega
        dcm = com[0:2] + com_vel[0:2] / omega
        dcm_dot_cmd = r["dcm_vel"] + p.k_dcm * (r["dcm"] - dcm)
        vrp_cmd = dcm - dcm_dot_cmd / omega
        acc_xy = omega**2 * (com[0:2] - vrp_cmd)
        acc_z = (
            r["com_acc"][2] + g["com_z_kp"] * (r["com"][2] - com[2]) + g["com_z_kd"] * (r["com_vel"][2] - com_vel[2])
        )
        j_com = terms.com_jacobian
        task(w["com"], ca.horzcat(j_com, ca.repmat(zeros_w, 3, 1)), ca.vertcat(acc_xy, acc_z) - com_bias)
        # torso upright
        _, rot_t, tw_t, ac_t = frames["torso"]
        j_t = jacs["torso"][3:6, :]
        acc_t = -g["torso_kp"] * rot_error(rot_t) - g["torso_kd"] * tw_t[3:6]
        task(w["torso"], ca.horzcat(j_t, ca.repmat(zeros_w, 3, 1)), acc_t - ac_t[3:6])
        # feet: swing PD or stance hold, by contact flag
        for k, foot in enumerate(FEET):
            pos, rot, tw, ac = frames[f"{foot}_foot"]
            fr = r[f"{foot}_foot"]
            contact = r["contact"][k]
            swing_lin = fr[6:9] + g["swing_kp"] * (fr[0:3] - pos) + g["swing_kd"] * (fr[3:6] - tw[0:3])
            swing_ang = -g["swing_kp"] * rot_error(rot) - g["swing_kd"] * tw[3:6]
            target = contact * (-g["stance_kd"] * tw) + (1 - contact) * ca.vertcat(swing_lin, swing_ang)
            weight = contact * w["stance"] + (1 - contact) * w["swing"]
            task(weight, ca.horzcat(jacs[f"{foot}_foot"], ca.repmat(zeros_w, 6, 1)), target - ac)
        # CoP at the sole centre (its moment about the centre's horizontal axes), weight share
        fz_rows = []
        for k in range(len(FEET)):
            col = nv + 6 * k
            row_cop = ca.SX.zeros(2, self.n)
            row_cop[0, col + 3] = TORQUE_UNIT
            row_cop[1, col + 4] = TORQUE_UNIT
            task(w["cop"], row_cop, ca.SX.zeros(2))
            row_fz = ca.SX.zeros(1, self.n)
            row_fz[0, col + 2] = FORCE_UNIT
            fz_rows.append(row_fz)
        share = r["share"]
        both = r["contact"][0] * r["contact"][1]
        task(both * w["weight_share"], (1 - share) * fz_rows[0] - share * fz_rows[1], ca.SX.zeros(1))
        # regularisation and torque rate
        task(w["qdd"], ca.horzcat(ca.SX.eye(nv), ca.SX.zeros(nv, self.n_w)), ca.SX.zeros(nv))
        select_w = ca.horzcat(ca.SX.zeros(self.n_w, nv), ca.SX.eye(self.n_w))
        # a sole's wrench: w_rho |least x_w|^2 (self.least); a foot off the ground has its wrench held at
        # zero by the bounds, where a unit weight changes no solution but keeps the Hessian well
        # conditioned (single precision needs it)
        for k in range(len(FEET)):
            rows = select_w[6 * k : 6 * k + 6, :]
            task(w["rho"] * r["contact"][k], ca.mtimes(ca.DM(self.least[k]), rows), ca.SX.zeros(6))
            task(1 - r["contact"][k], rows, ca.SX.zeros(6))
        task(w["torque_rate"], t_mat, tau_prev - t0)

        a_all, b_all = ca.vertcat(*cost_a), ca.vertcat(*cost_b)
        hess = ca.mtimes(a_all.T, a_all)
        grad = -ca.mtimes(a_all.T, b_all)

        # constraints: base dynamics, torque limits, each sole's cone faces, its wrench (zero off contact)
        big = QP_INF  # rg_qp: no bound
        face_rows = [ca.mtimes(ca.DM(f) @ unit, select_w[6 * k : 6 * k + 6, :]) for k, f in enumerate(self.faces)]
        n_faces = sum(len(f) for f in self.faces)
        free = ca.vertcat(*(ca.if_else(r["contact"][k] > 0.5, big, 0.0) * ca.DM.ones(6) for k in range(2)))
        a_con = ca.vertcat(dyn[0:6, :], t_mat, *face_rows, select_w)
        lo = ca.vertcat(-bias[0:6], -self.tau_max - t0, -big * ca.DM.ones(n_faces), -free)
        hi = ca.vertcat(-bias[0:6], self.tau_max - t0, ca.DM.zeros(n_faces), free)
        extras = ca.vertcat(com, com_vel, dcm)
        return ca.Function(
            "wbc_qp",
            [q, v, ref, tau_prev],
            [hess, grad, a_con, lo, hi, t_mat, t0, extras],
            ["q", "v", "ref", "tau_prev"],
            ["H", "g", "A", "lo", "hi", "T", "t0", "state"],
        )
