"""Rigid-body dynamics of a URDF tree on a fixed or a floating base, built symbolically.

Conventions (Pinocchio's): on a floating base (its free flyer) ``q = [base position in the world (3),
base orientation as a unit quaternion (x, y, z, w), joint positions]`` and ``v = [base linear velocity,
base angular velocity, joint velocities]``, the base velocities expressed in the base frame; on a fixed
base the root link's frame is the world's and ``q``, ``v`` hold the joints alone. Accelerations are the
time derivatives of ``v``. Link frames are the URDF's (a child link's frame is its joint's frame after
the joint's motion). ``M(q) dv + b(q, v) = tau``, where on a floating base ``tau``'s first six entries
are the force and moment on the base about its origin, in the base frame.

A mimic joint has no coordinate of its own: it moves by ``multiplier * q_j + offset`` of the joint it
follows. The tree algorithms run over every moving joint (the *full* coordinates, ``v_full = G v``) and
fold their results back (``G^T tau``, ``G^T M G``), which is what Pinocchio computes for mimic joints;
forward dynamics keep the articulated-body algorithm and project its answer onto the mimic rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from base.errors import BadValueError, UnknownNameError
from models.common import spatial as sp
from models.common.linalg import Sym, cholesky_solve, rot_rpy_np, skew
from models.common.urdf_tree import Joint, Tree, bodies, placed

GRAVITY = 9.81


def quat_matrix(quat: ca.SX) -> ca.SX:
    """Rotation matrix of the quaternion ``(x, y, z, w)``, that of its unit multiple.

    The homogeneous form: with ``s = 2 / |quat|^2`` each product of two components is scaled by ``s``,
    which equals normalising first (``2 x' y' = s x y``) for one division and no square root. A unit
    quaternion gives the usual matrix; the zero quaternion has no rotation (its entries are not finite).
    """
    x, y, z, w = (quat[i] for i in range(4))
    s = 2 / (x * x + y * y + z * z + w * w)
    return ca.vertcat(
        ca.horzcat(1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)),
        ca.horzcat(s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)),
        ca.horzcat(s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)),
    )


@dataclass(frozen=True)
class Body:
    """Links fixed together and moved by one joint (or the floating base), for the tree algorithms.

    The body's frame is its first link's. ``parent`` is the parent body's index (-1: the base);
    ``rot``/``pos`` place the joint's frame in the parent body's frame; ``mass``/``first``/``inertia``
    are the body's (all its links) about its frame's origin.
    """

    joint: Joint | None
    parent: int
    rot: np.ndarray
    pos: np.ndarray
    mass: float
    first: np.ndarray
    inertia: np.ndarray


def merge_bodies(tree: Tree) -> list[Body]:
    """The tree's bodies, the base first and every body after its parent."""
    groups = bodies(tree)
    head_of = {link: head for head, links in groups.items() for link in links}
    parent_joint = {j.child: j for j in tree.joints}
    pose: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # each link in its body's frame
    for link in tree.links:
        j = parent_joint.get(link)
        if j is None or j.moves:
            pose[link] = (np.eye(3), np.zeros(3))
        else:
            r, p = pose[j.parent]
            pose[link] = (r @ rot_rpy_np(j.rpy), p + r @ j.xyz)
    index: dict[str, int] = {}
    out: list[Body] = []
    for head in groups:  # in tree order: a body's parent comes first
        parts = [placed(tree.inertials[link], *pose[link]) for link in groups[head]]
        m = sum(x[0] for x in parts)
        h = sum((x[1] for x in parts), np.zeros(3))
        i_o = sum((x[2] for x in parts), np.zeros((3, 3)))
        j = parent_joint.get(head)
        if j is None:
            out.append(Body(None, -1, np.eye(3), np.zeros(3), m, h, 0.5 * (i_o + i_o.T)))
        else:
            r, p = pose[j.parent]
            out.append(
                Body(
                    j,
                    index[head_of[j.parent]],
                    sp.snap(r @ rot_rpy_np(j.rpy)),
                    p + r @ j.xyz,
                    m,
                    h,
                    0.5 * (i_o + i_o.T),
                )
            )
        index[head] = len(out) - 1
    return out


class TreeDynamics:
    """Symbolic dynamics, frames and CoM of a URDF tree on its base (``tree.base``)."""

    def __init__(self, tree: Tree) -> None:
        self.tree = tree
        self.floating = tree.floating
        self.joint_names = tuple(j.name for j in tree.independent)
        self.nj = len(self.joint_names)
        self.base_nq, self.base_nv = (7, 6) if self.floating else (0, 0)
        self.nq, self.nv = self.base_nq + self.nj, self.base_nv + self.nj
        self._index = {name: k for k, name in enumerate(self.joint_names)}
        self.bodies = merge_bodies(tree)
        if [b.joint.name for b in self.bodies[1:] if b.joint] != [j.name for j in tree.moving]:
            raise AssertionError("the bodies are not in the joints' order")
        #: Size of the full coordinates (every moving joint its own), and the mimic bodies
        #: ``(body, body it follows, multiplier)``.
        self.nfull = self.base_nv + len(self.bodies) - 1
        body_of = {b.joint.name: k for k, b in enumerate(self.bodies) if b.joint}
        self._mimics = [
            (k, body_of[b.joint.mimic.joint], b.joint.mimic.multiplier)
            for k, b in enumerate(self.bodies)
            if b.joint and b.joint.mimic
        ]

    # --- coordinates ---------------------------------------------------------------------------

    def _position(self, j: Joint, q: Sym) -> Sym:
        """Joint ``j``'s position from ``q`` (a mimic joint's by its rule)."""
        if j.mimic is None:
            return q[self.base_nq + self._index[j.name]]
        x = q[self.base_nq + self._index[j.mimic.joint]]
        x = x * j.mimic.multiplier if j.mimic.multiplier != 1 else x
        return x + j.mimic.offset if j.mimic.offset != 0 else x

    def _rate(self, j: Joint, v: Sym) -> Sym:
        """Joint ``j``'s rate (or acceleration) from ``v`` (or ``dv``)."""
        if j.mimic is None:
            return v[self.base_nv + self._index[j.name]]
        x = v[self.base_nv + self._index[j.mimic.joint]]
        return x * j.mimic.multiplier if j.mimic.multiplier != 1 else x

    def _col(self, k: int) -> int:
        """Body ``k``'s joint's entry in the full coordinates."""
        return self.base_nv + k - 1

    def _fold(self) -> ca.DM:
        """``G`` (nfull x nv): the full coordinates' rates from ``v``."""
        rows, cols, vals = list(range(self.base_nv)), list(range(self.base_nv)), [1.0] * self.base_nv
        for k, b in enumerate(self.bodies[1:], start=1):
            assert b.joint is not None
            rule = b.joint.mimic
            rows.append(self._col(k))
            cols.append(self.base_nv + self._index[rule.joint if rule else b.joint.name])
            vals.append(rule.multiplier if rule else 1.0)
        return ca.DM(ca.Sparsity.triplet(self.nfull, self.nv, rows, cols), vals)

    def _reduce(self, x: ca.SX, both: bool = False) -> ca.SX:
        """``G^T x`` (a vector or, ``both``, ``G^T x G``): full coordinates folded into ``v``'s."""
        if not self._mimics:
            return x
        g = self._fold()
        out = ca.mtimes(g.T, x)
        return ca.mtimes(out, g) if both else out

    def _base_pose(self, q: ca.SX) -> tuple[Sym, Sym]:
        """The root frame's position and rotation in the world."""
        if self.floating:
            return q[0:3], quat_matrix(q[3:7])
        return ca.DM.zeros(3), ca.DM.eye(3)

    def _joint_placement(self, j: Joint, q: ca.SX) -> tuple[Sym, Sym, Sym, Sym]:
        """Child frame in the parent's (rotation, origin) at ``q``, and the joint's angular and linear axis."""
        r: Sym = ca.DM(sp.snap(rot_rpy_np(j.rpy)))
        p: Sym = ca.DM(j.xyz)
        zero = ca.DM.zeros(3)
        if j.kind in ("revolute", "continuous"):
            angle = self._position(j, q)
            return ca.mtimes(r, sp.axis_rotation(j.axis, ca.cos(angle), ca.sin(angle))), p, ca.DM(j.axis), zero
        if j.kind == "prismatic":
            return r, p + ca.mtimes(r, ca.DM(j.axis)) * self._position(j, q), zero, ca.DM(j.axis)
        return r, p, zero, zero

    def _kinematics(self, q: ca.SX, v: Sym, dv: Sym, gravity: float) -> tuple[dict, dict, dict, dict, dict]:
        """Per link, in its own frame: angular velocity, origin velocity, angular acceleration, classical
        acceleration of the origin (plus gravity's fiction), and the placement relative to the parent."""
        tree = self.tree
        up = ca.DM([0, 0, gravity])
        # kinematics, root first: angular velocity w, origin velocity vel, angular and linear acceleration
        w: dict[str, Sym]
        vel: dict[str, Sym]
        alpha: dict[str, Sym]
        acc: dict[str, Sym]
        if self.floating:
            w, vel, alpha = {tree.root: v[3:6]}, {tree.root: v[0:3]}, {tree.root: dv[3:6]}
            # classical acceleration of the base origin (v is in the moving frame), plus gravity's fiction
            acc = {tree.root: dv[0:3] + ca.cross(v[3:6], v[0:3]) + ca.mtimes(quat_matrix(q[3:7]).T, up)}
        else:
            zero = ca.DM.zeros(3)
            w, vel, alpha, acc = {tree.root: zero}, {tree.root: zero}, {tree.root: zero}, {tree.root: up}
        rel: dict[str, tuple[Sym, Sym]] = {}
        for j in tree.joints:
            r, p, s_w, s_v = self._joint_placement(j, q)
            qd: Sym | float = self._rate(j, v) if j.moves else 0.0
            qdd: Sym | float = self._rate(j, dv) if j.moves else 0.0
            rel[j.child] = (r, p)
            wp, vp, ap, lp = w[j.parent], vel[j.parent], alpha[j.parent], acc[j.parent]
            w_c = ca.mtimes(r.T, wp) + s_w * qd
            w_parent_in_child = ca.mtimes(r.T, wp)
            w[j.child] = w_c
            vel[j.child] = ca.mtimes(r.T, vp + ca.cross(wp, p)) + s_v * qd
            alpha[j.child] = ca.mtimes(r.T, ap) + s_w * qdd + ca.cross(w_parent_in_child, s_w * qd)
            acc[j.child] = (
                ca.mtimes(r.T, lp + ca.cross(ap, p) + ca.cross(wp, ca.cross(wp, p)))
                + 2 * ca.cross(w_parent_in_child, s_v * qd)
                + s_v * qdd
            )
        return w, vel, alpha, acc, rel

    def placements(self, q: ca.SX) -> dict[str, tuple[Sym, Sym]]:
        """World position and rotation of every link frame."""
        tree = self.tree
        out: dict[str, tuple[Sym, Sym]] = {tree.root: self._base_pose(q)}
        for j in tree.joints:
            p_par, r_par = out[j.parent]
            r, p, _, _ = self._joint_placement(j, q)
            out[j.child] = (p_par + ca.mtimes(r_par, p), ca.mtimes(r_par, r))
        return out

    def frame_pose(self, q: ca.SX, link: str) -> tuple[Sym, Sym]:
        """Position (3) and rotation (3x3) of ``link``'s frame in the world."""
        if link not in self.tree.inertials:
            raise UnknownNameError(f"no link '{link}' (links: {', '.join(self.tree.links)})")
        return self.placements(q)[link]

    def frame_motion(self, q: ca.SX, v: Sym, link: str) -> tuple[Sym, Sym]:
        """``(J v, Jdot v)`` of ``link``'s frame: linear (of its origin) over angular, world-aligned axes."""
        _, rot = self.frame_pose(q, link)
        w, vel, alpha, acc, _ = self._kinematics(q, v, ca.SX.zeros(self.nv), 0.0)
        twist = ca.vertcat(ca.mtimes(rot, vel[link]), ca.mtimes(rot, w[link]))
        accel = ca.vertcat(ca.mtimes(rot, acc[link]), ca.mtimes(rot, alpha[link]))
        return twist, accel

    def motions(
        self, q: ca.SX, v: ca.SX, links: list[str]
    ) -> tuple[dict[str, tuple[Sym, Sym, Sym, Sym]], tuple[Sym, Sym, Sym]]:
        """One kinematics pass for many frames and the CoM.

        Returns per link ``(position, rotation, J v, Jdot v)`` (as :meth:`frame_motion`) and for the CoM
        ``(com, J_com v, Jdot_com v)``, all in world axes.
        """
        place = self.placements(q)
        w, vel, alpha, acc, _ = self._kinematics(q, v, ca.SX.zeros(self.nv), 0.0)
        frames: dict[str, tuple[Sym, Sym, Sym, Sym]] = {}
        for link in links:
            p, r = place[link]
            frames[link] = (
                p,
                r,
                ca.vertcat(ca.mtimes(r, vel[link]), ca.mtimes(r, w[link])),
                ca.vertcat(ca.mtimes(r, acc[link]), ca.mtimes(r, alpha[link])),
            )
        total = sum(self.tree.inertials[k].mass for k in self.tree.links)
        c_sum: Sym = ca.DM.zeros(3)
        v_sum: Sym = ca.DM.zeros(3)
        a_sum: Sym = ca.DM.zeros(3)
        for link, (p, r) in place.items():
            ine = self.tree.inertials[link]
            if ine.mass <= 0:
                continue
            c = ca.DM(ine.com)
            c_sum = c_sum + ine.mass * (p + ca.mtimes(r, c))
            v_sum = v_sum + ine.mass * ca.mtimes(r, vel[link] + ca.cross(w[link], c))
            a_link = acc[link] + ca.cross(alpha[link], c) + ca.cross(w[link], ca.cross(w[link], c))
            a_sum = a_sum + ine.mass * ca.mtimes(r, a_link)
        return frames, (c_sum / total, v_sum / total, a_sum / total)

    def frame_jacobian(self, q: ca.SX, link: str) -> ca.SX:
        """6 x nv Jacobian of ``link``'s frame (linear over angular, world-aligned axes)."""
        v = ca.SX.sym("v", self.nv)
        twist, _ = self.frame_motion(q, v, link)
        jac = ca.jacobian(twist, v)  # the twist is linear in v: the Jacobian does not depend on it
        return ca.substitute(jac, v, ca.DM.zeros(self.nv))

    def com(self, q: ca.SX) -> Sym:
        """Centre of mass in the world."""
        total = sum(self.tree.inertials[k].mass for k in self.tree.links)
        if total <= 0:
            raise BadValueError("the URDF has no mass")
        acc_sum: Sym = ca.DM.zeros(3)
        for link, (p, r) in self.placements(q).items():
            ine = self.tree.inertials[link]
            if ine.mass > 0:
                acc_sum = acc_sum + ine.mass * (p + ca.mtimes(r, ca.DM(ine.com)))
        return acc_sum / total

    # --- tree algorithms over the bodies (spatial vectors in body frames) ----------------------

    def _body_placements(self, q: ca.SX) -> list[sp.Placement]:
        """Each body's frame in its parent's at ``q`` (index 0, the base, is a placeholder)."""
        out = [sp.Placement(np.eye(3), np.zeros(3))]
        for b in self.bodies[1:]:
            j = b.joint
            assert j is not None
            angle = self._position(j, q)
            if j.kind == "prismatic":
                out.append(sp.Placement(b.rot, b.pos, slide=ca.DM(sp.snap(j.axis)) * angle))
            else:
                turn = sp.axis_rotation(j.axis, ca.cos(angle), ca.sin(angle))
                out.append(sp.Placement(b.rot, b.pos, turn=turn))
        return out

    def _subspace(self, k: int) -> sp.Motion:
        """Body ``k``'s joint's motion per unit velocity, in its frame."""
        j = self.bodies[k].joint
        assert j is not None
        axis, zero = ca.DM(sp.snap(j.axis)), ca.DM.zeros(3)
        return (zero, axis) if j.kind == "prismatic" else (axis, zero)

    def _inertia(self, k: int) -> sp.Inertia:
        b = self.bodies[k]
        return ca.DM(b.mass), ca.DM(b.first), ca.DM(b.inertia)

    def _gravity(self, q: ca.SX) -> Sym:
        """Gravity's upward acceleration (what the tree algorithms give the base), in the base frame."""
        up = ca.DM([0.0, 0.0, GRAVITY])
        return ca.mtimes(quat_matrix(q[3:7]).T, up) if self.floating else up

    def _velocities(self, place: list[sp.Placement], v: Sym) -> tuple[list[sp.Motion], list[sp.Motion]]:
        """Each body's velocity, and the acceleration its own joint's rate adds while it moves
        (``v_k x S_k qd_k``), in its frame."""
        vel: list[sp.Motion] = [self._base_motion(v)]
        bias: list[sp.Motion] = [(ca.DM.zeros(3), ca.DM.zeros(3))]
        for k, b in enumerate(self.bodies[1:], start=1):
            assert b.joint is not None
            sqd = sp.scale(self._subspace(k), self._rate(b.joint, v))
            vel.append(sp.add(place[k].motion_to_child(vel[b.parent]), sqd))
            bias.append(sp.cross_motion(vel[k], sqd))
        return vel, bias

    def _base_motion(self, v: Sym) -> sp.Motion:
        """The base's velocity (or acceleration) as a motion ``(w, v)``: zero on a fixed base."""
        return (v[3:6], v[0:3]) if self.floating else (ca.DM.zeros(3), ca.DM.zeros(3))

    def rnea(self, q: ca.SX, v: Sym, dv: Sym) -> ca.SX:
        """Generalised forces ``tau`` for the motion ``(q, v, dv)`` (recursive Newton-Euler over the bodies)."""
        place = self._body_placements(q)
        vel, bias = self._velocities(place, v)
        acc: list[sp.Motion] = [sp.add(self._base_motion(dv), (ca.DM.zeros(3), self._gravity(q)))]
        for k, b in enumerate(self.bodies[1:], start=1):
            assert b.joint is not None
            a = sp.add(place[k].motion_to_child(acc[b.parent]), sp.scale(self._subspace(k), self._rate(b.joint, dv)))
            acc.append(sp.add(a, bias[k]))
        force: list[sp.Force] = []
        for k in range(len(self.bodies)):
            inertia = self._inertia(k)
            force.append(
                sp.add(sp.inertia_times(inertia, acc[k]), sp.cross_force(vel[k], sp.inertia_times(inertia, vel[k])))
            )
        tau: list[Sym] = [ca.SX(0)] * self.nfull
        for k in range(len(self.bodies) - 1, 0, -1):
            tau[self._col(k)] = sp.pair(self._subspace(k), force[k])
            parent = self.bodies[k].parent
            force[parent] = sp.add(force[parent], place[k].force_to_parent(force[k]))
        if self.floating:
            n0, f0 = force[0]
            tau[0:6] = [f0[0], f0[1], f0[2], n0[0], n0[1], n0[2]]
        return self._reduce(ca.vertcat(*tau))

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        """``M(q)`` by the composite-rigid-body algorithm: each joint's column walks up to the root only."""
        place = self._body_placements(q)
        comp: list[sp.Inertia] = [self._inertia(k) for k in range(len(self.bodies))]
        m = ca.SX.zeros(self.nfull, self.nfull)
        for k in range(len(self.bodies) - 1, 0, -1):
            col = self._col(k)
            s = self._subspace(k)
            f = sp.inertia_times(comp[k], s)
            m[col, col] = sp.pair(s, f)
            at = k
            while True:
                f = place[at].force_to_parent(f)
                at = self.bodies[at].parent
                if at == 0:
                    break
                m[self._col(at), col] = m[col, self._col(at)] = sp.pair(self._subspace(at), f)
            for r in range(3 if self.floating else 0):
                m[r, col] = m[col, r] = f[1][r]
                m[3 + r, col] = m[col, 3 + r] = f[0][r]
            parent = self.bodies[k].parent
            if parent or self.floating:
                comp[parent] = sp.add3(comp[parent], place[k].inertia_to_parent(comp[k]))
        if not self.floating:
            return self._reduce(m, both=True)
        mass, h, i_o = comp[0]
        hx = skew(h)
        m[0:3, 0:3] = mass * ca.SX.eye(3)
        m[0:3, 3:6] = -hx
        m[3:6, 0:3] = hx
        m[3:6, 3:6] = i_o
        return self._reduce(m, both=True)

    def bias_forces(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """``b(q, v)``: Coriolis, centrifugal and gravity forces."""
        return self.rnea(q, v, ca.SX.zeros(self.nv))

    def forward_dynamics(self, q: ca.SX, v: ca.SX, tau: ca.SX) -> ca.SX:
        """``dv = M(q)^-1 (tau - b(q, v))`` by the articulated-body algorithm (body frames; gravity as an
        upward acceleration of the base): fewer operations than factoring ``M`` along the tree, and better
        conditioned. With mimic joints the tree is solved with each joint free, then projected onto the
        mimic rules: ``a = a0 + Y l`` with ``Y = M_full^-1 C^T`` (one pass without velocities per rule)
        and ``(C Y) l = -C a0``, ``C a = 0`` the rules' accelerations."""
        place = self._body_placements(q)
        nb = len(self.bodies)
        vel, bias = self._velocities(place, v)
        art = [sp.articulated(self._inertia(k)) for k in range(nb)]
        big_u: list[sp.Force] = [(ca.DM.zeros(3), ca.DM.zeros(3))] * nb
        d_inv: list[Sym] = [ca.SX(0)] * nb
        reduced: list[sp.Articulated] = list(art)
        for k in range(nb - 1, 0, -1):
            s = self._subspace(k)
            big_u[k] = sp.articulated_times(art[k], s)
            d_inv[k] = 1 / sp.pair(s, big_u[k])
            reduced[k] = sp.outer_update(art[k], big_u[k], d_inv[k])
            parent = self.bodies[k].parent
            if parent or self.floating:
                art[parent] = sp.add3(art[parent], place[k].articulated_to_parent(reduced[k]))
        aba = _Articulated(self, place, art, big_u, d_inv, reduced, bias)
        joint_tau: list[Sym] = [ca.SX(0)] * nb
        for k, b in enumerate(self.bodies[1:], start=1):
            assert b.joint is not None
            if b.joint.mimic is None:
                joint_tau[k] = tau[self.base_nv + self._index[b.joint.name]]
        p_a = [sp.cross_force(vel[k], sp.inertia_times(self._inertia(k), vel[k])) for k in range(nb)]
        base_tau = (tau[3:6], tau[0:3]) if self.floating else None
        g_base = self._gravity(q)
        a0 = aba.solve(p_a, joint_tau, base_tau, (ca.DM.zeros(3), g_base), with_bias=True)
        if self._mimics:
            a0 = self._project(aba, a0)
        joints = [a0[k] for k in range(1, nb) if not self._is_mimic(k)]
        if not self.floating:
            return ca.vertcat(*joints)
        w0, l0 = a0[0]
        return ca.vertcat(l0[0] - g_base[0], l0[1] - g_base[1], l0[2] - g_base[2], w0[0], w0[1], w0[2], *joints)

    def _is_mimic(self, k: int) -> bool:
        joint = self.bodies[k].joint
        return joint is not None and joint.mimic is not None

    def _project(self, aba: _Articulated, a0: list) -> list:
        """The free tree's accelerations ``a0`` (base motion, then each body's joint) projected onto the
        mimic rules (see :meth:`forward_dynamics`)."""
        nb = len(self.bodies)
        zero: sp.Force = (ca.DM.zeros(3), ca.DM.zeros(3))
        responses = []
        for k, src, mult in self._mimics:
            unit: list[Sym] = [ca.SX(0)] * nb
            unit[k], unit[src] = ca.SX(1), ca.SX(-mult)
            none: list[sp.Force] = [zero] * nb
            base = zero if self.floating else None
            responses.append(aba.solve(none, unit, base, zero, with_bias=False))

        def rule(a: list) -> list[Sym]:
            return [a[k] - mult * a[src] for k, src, mult in self._mimics]

        gram = ca.vertcat(*(ca.horzcat(*rule(y)) for y in responses)).T
        lam = cholesky_solve(gram, -ca.vertcat(*rule(a0)))
        out = list(a0)
        for i, y in enumerate(responses):
            out[0] = sp.add(out[0], sp.scale(y[0], lam[i]))
            for k in range(1, nb):
                out[k] = out[k] + lam[i] * y[k]
        return out

    def rnea_derivatives(self, q: ca.SX, v: ca.SX, dv: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(d tau / dq, d tau / dv)`` of :meth:`rnea`, ``dq`` in the tangent space (Pinocchio's convention).

        Analytic, after Carpentier and Mansard's recursion: every quantity is written in the inertial
        frame that coincides with the base's at this instant, where a joint's motion ``S_j`` turns its
        whole subtree (``d X / d q_j = S_j x X`` for the subtree's motions, forces and inertias) and adds
        one motion to the subtree's velocities (``v_parent x S_j``) and accelerations. The entry of
        body ``k`` and its ancestor ``j`` then costs a few six-vector dot products, with ``k``'s
        composite inertia, composite inertia rate and composite force; no Jacobian of the whole RNEA
        is taken. ``tests/test_rbd.py`` checks it against Pinocchio and against that Jacobian.
        """
        nb = len(self.bodies)
        zero = ca.DM.zeros(3)
        units: list[Sym] = [ca.DM(np.eye(3)[:, i]) for i in range(3)]
        gravity: sp.Motion = (zero, self._gravity(q))
        # per body: its columns' motion S, and for each column the change of the subtree's velocity per
        # unit q_j (d_vq), of its acceleration per unit q_j (d_aq) and per unit qd_j (d_av)
        base_cols: list[sp.Motion] = [(zero, e) for e in units] + [(e, zero) for e in units]
        cols: list[list[sp.Motion]] = [base_cols if self.floating else []]
        vel: list[sp.Motion] = [self._base_motion(v)]
        acc: list[sp.Motion] = [sp.add(self._base_motion(dv), gravity)]
        d_vq: list[list[sp.Motion]] = [[(zero, zero)] * len(cols[0])]
        d_aq: list[list[sp.Motion]] = [[sp.cross_motion(gravity, s) for s in cols[0]]]
        d_av: list[list[sp.Motion]] = [[sp.cross_motion(vel[0], s) for s in cols[0]]]
        rot: list[Sym] = [ca.DM.eye(3)]
        pos: list[Sym] = [zero]
        for k, b in enumerate(self.bodies[1:], start=1):
            j, lam = b.joint, b.parent
            assert j is not None
            axis = ca.mtimes(rot[lam], ca.DM(sp.snap(b.rot @ sp.snap(j.axis))))
            p = pos[lam] + ca.mtimes(rot[lam], ca.DM(b.pos))
            r = ca.mtimes(rot[lam], ca.DM(b.rot))
            angle = self._position(j, q)
            if j.kind == "prismatic":
                p = p + axis * angle
                s: sp.Motion = (zero, axis)
            else:
                r = ca.mtimes(r, sp.axis_rotation(j.axis, ca.cos(angle), ca.sin(angle)))
                s = (axis, sp.cross(p, axis))
            rot.append(r)
            pos.append(p)
            qd, qdd = self._rate(j, v), self._rate(j, dv)
            vel.append(sp.add(vel[lam], sp.scale(s, qd)))
            moving = sp.cross_motion(vel[k], s)
            acc.append(sp.add(sp.add(acc[lam], sp.scale(s, qdd)), sp.scale(moving, qd)))
            dvq = sp.cross_motion(vel[lam], s)
            cols.append([s])
            d_vq.append([dvq])
            d_aq.append([sp.add(sp.cross_motion(acc[lam], s), sp.cross_motion(vel[lam], dvq))])
            d_av.append([sp.add(moving, dvq)])
        # each body's inertia, momentum, force and inertia rate in that frame; summed over subtrees below
        comp: list[sp.Inertia] = [sp.place_inertia(self._inertia(k), rot[k], pos[k]) for k in range(nb)]
        mom = [sp.inertia_times(comp[k], vel[k]) for k in range(nb)]
        force = [sp.add(sp.inertia_times(comp[k], acc[k]), sp.cross_force(vel[k], mom[k])) for k in range(nb)]
        rate = [sp.inertia_rate(comp[k], vel[k]) for k in range(nb)]
        d_q = ca.SX.zeros(self.nfull, self.nfull)
        d_v = ca.SX.zeros(self.nfull, self.nfull)

        def rate_times(k: int, m: sp.Motion) -> tuple[sp.Force, sp.Force]:
            # (D m, D^T m) with D = (the subtree's inertia rate, symmetric) + (m -> m x* momentum,
            # antisymmetric)
            sym, extra = sp.matrix_times(rate[k], m), sp.cross_force(m, mom[k])
            return sp.add(sym, extra), (sym[0] - extra[0], sym[1] - extra[1])

        def column(k: int, c: int) -> int:
            return c if k == 0 else self._col(k)

        for k in range(nb - 1, -1, -1):
            chain = [k]  # k and its ancestors
            while chain[-1] != 0:
                chain.append(self.bodies[chain[-1]].parent)
            for c, s in enumerate(cols[k]):
                row = column(k, c)
                d_s, psi_v = rate_times(k, s)
                psi_a = sp.inertia_times(comp[k], s)
                # this column against itself and every ancestor's columns (the ancestor's q turns k's S)
                for at in chain:
                    for c2, s2 in enumerate(cols[at]):
                        col = column(at, c2)
                        d_q[row, col] = sp.pair(d_aq[at][c2], psi_a) + sp.pair(d_vq[at][c2], psi_v)
                        d_v[row, col] = sp.pair(d_av[at][c2], psi_a) + sp.pair(s2, psi_v)
                if k == 0:
                    continue
                # the ancestors' rows for this column: their fixed S against the subtree's change
                phi_q = sp.add(
                    sp.add(sp.cross_force(s, force[k]), sp.inertia_times(comp[k], d_aq[k][c])),
                    rate_times(k, d_vq[k][c])[0],
                )
                phi_v = sp.add(sp.inertia_times(comp[k], d_av[k][c]), d_s)
                for at in chain[1:]:
                    for c2, s2 in enumerate(cols[at]):
                        d_q[column(at, c2), row] = sp.pair(s2, phi_q)
                        d_v[column(at, c2), row] = sp.pair(s2, phi_v)
            if k > 0:
                lam = self.bodies[k].parent
                comp[lam] = sp.add3(comp[lam], comp[k])
                mom[lam] = sp.add(mom[lam], mom[k])
                force[lam] = sp.add(force[lam], force[k])
                rate[lam] = rate[lam] + rate[k]
        return self._reduce(d_q, both=True), self._reduce(d_v, both=True)


@dataclass(frozen=True)
class _Articulated:
    """The articulated-body inertias of one state, solved for any joint forces (forward dynamics)."""

    dyn: TreeDynamics
    place: list[sp.Placement]
    art: list[sp.Articulated]
    big_u: list[sp.Force]
    d_inv: list[Sym]
    reduced: list[sp.Articulated]
    bias: list[sp.Motion]

    def solve(
        self,
        p_a: list[sp.Force],
        joint_tau: list[Sym],
        base_tau: sp.Force | None,
        base_acc: sp.Motion,
        *,
        with_bias: bool,
    ) -> list:
        """Accelerations for the bias forces ``p_a`` and joint forces: ``[base motion (w, v), qdd of body 1,
        ...]``; the base's from ``IA a = base_tau - pA`` on a floating base, else ``base_acc``."""
        dyn, nb = self.dyn, len(self.art)
        p_a = list(p_a)
        u: list[Sym] = [ca.SX(0)] * nb
        for k in range(nb - 1, 0, -1):
            s = dyn._subspace(k)
            u[k] = joint_tau[k] - sp.pair(s, p_a[k])
            pa = sp.add(p_a[k], sp.scale(self.big_u[k], u[k] * self.d_inv[k]))
            if with_bias:
                pa = sp.add(pa, sp.articulated_times(self.reduced[k], self.bias[k]))
            parent = dyn.bodies[k].parent
            if parent or dyn.floating:
                p_a[parent] = sp.add(p_a[parent], self.place[k].force_to_parent(pa))
        if base_tau is not None:  # the base: IA a = tau_base - pA, in (w, v) order
            big_a, big_b, big_c = self.art[0]
            ia = ca.vertcat(ca.horzcat(big_a, big_b), ca.horzcat(big_b.T, big_c))
            rhs = ca.vertcat(base_tau[0] - p_a[0][0], base_tau[1] - p_a[0][1])
            a0 = cholesky_solve(ia, rhs)
            base_acc = (a0[0:3], a0[3:6])
        acc: list[sp.Motion] = [base_acc]
        out: list = [base_acc]
        for k, b in enumerate(dyn.bodies[1:], start=1):
            a = self.place[k].motion_to_child(acc[b.parent])
            if with_bias:
                a = sp.add(a, self.bias[k])
            qdd = (u[k] - sp.pair(a, self.big_u[k])) * self.d_inv[k]
            acc.append(sp.add(a, sp.scale(dyn._subspace(k), qdd)))
            out.append(qdd)
        return out
