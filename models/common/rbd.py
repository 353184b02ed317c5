"""Floating-base rigid-body dynamics of a URDF tree, built symbolically (recursive Newton-Euler).

Conventions (Pinocchio's free flyer): ``q = [base position in the world (3), base orientation as a
unit quaternion (x, y, z, w), joint positions]`` and ``v = [base linear velocity, base angular
velocity, joint velocities]``, the base velocities expressed in the base frame; accelerations are the
time derivatives of ``v``. Link frames are the URDF's (a child link's frame is its joint's frame
after the joint's motion). ``M(q) dv + b(q, v) = tau``, where ``tau``'s first six entries are the
force and moment on the base about its origin, in the base frame.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.common.linalg import Sym, rot_rpy, skew
from models.common.urdf import Joint, Tree

GRAVITY = 9.81


def quat_matrix(quat: ca.SX) -> ca.SX:
    """Rotation matrix of the unit quaternion ``(x, y, z, w)`` (normalised here)."""
    x, y, z, w = (quat[i] for i in range(4))
    n = ca.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _axis_rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    k = ca.DM(axis)
    c, s = ca.cos(angle), ca.sin(angle)
    return c * ca.SX.eye(3) + s * skew(k) + (1 - c) * ca.mtimes(k, k.T)


class FloatingBase:
    """Symbolic ``mass_matrix``, ``bias_forces``, ``rnea`` of a URDF tree on a free-flying base."""

    def __init__(self, tree: Tree) -> None:
        self.tree = tree
        self.joint_names = tuple(j.name for j in tree.moving)
        self.nj = len(self.joint_names)
        self.nq, self.nv = 7 + self.nj, 6 + self.nj
        self._index = {name: k for k, name in enumerate(self.joint_names)}

    def _joint_placement(self, j: Joint, q: ca.SX) -> tuple[Sym, Sym, Sym, Sym]:
        """Child frame in the parent's (rotation, origin) at ``q``, and the joint's angular and linear axis."""
        r: Sym = rot_rpy(ca.DM(j.rpy))
        p: Sym = ca.DM(j.xyz)
        zero = ca.DM.zeros(3)
        if j.kind in ("revolute", "continuous"):
            return ca.mtimes(r, _axis_rotation(j.axis, q[7 + self._index[j.name]])), p, ca.DM(j.axis), zero
        if j.kind == "prismatic":
            return r, p + ca.mtimes(r, ca.DM(j.axis)) * q[7 + self._index[j.name]], zero, ca.DM(j.axis)
        return r, p, zero, zero

    def rnea(self, q: ca.SX, v: Sym, dv: Sym, gravity: float = GRAVITY) -> ca.SX:
        """Generalised forces ``tau`` for the motion ``(q, v, dv)`` (recursive Newton-Euler, body frames)."""
        w, _, alpha, acc, rel = self._kinematics(q, v, dv, gravity)
        return self._forces(w, alpha, acc, rel)

    def _kinematics(self, q: ca.SX, v: Sym, dv: Sym, gravity: float) -> tuple[dict, dict, dict, dict, dict]:
        """Per link, in its own frame: angular velocity, origin velocity, angular acceleration, classical
        acceleration of the origin (plus gravity's fiction), and the placement relative to the parent."""
        tree = self.tree
        rot0 = quat_matrix(q[3:7])
        # kinematics, root first: angular velocity w, origin velocity vel, angular and linear acceleration
        w: dict[str, Sym] = {tree.root: v[3:6]}
        vel: dict[str, Sym] = {tree.root: v[0:3]}
        alpha: dict[str, Sym] = {tree.root: dv[3:6]}
        # classical acceleration of the base origin (v is in the moving frame), plus gravity's fiction
        acc: dict[str, Sym] = {
            tree.root: dv[0:3] + ca.cross(v[3:6], v[0:3]) + ca.mtimes(rot0.T, ca.DM([0, 0, gravity]))
        }
        rel: dict[str, tuple[Sym, Sym]] = {}
        for j in tree.joints:
            r, p, s_w, s_v = self._joint_placement(j, q)
            k = self._index.get(j.name)
            qd: Sym | float = 0.0 if k is None else v[6 + k]
            qdd: Sym | float = 0.0 if k is None else dv[6 + k]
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

    def _forces(self, w: dict, alpha: dict, acc: dict, rel: dict) -> ca.SX:
        tree = self.tree
        # dynamics, leaves first: force f and moment n (about the link origin) from the parent
        f: dict[str, Sym] = {}
        n: dict[str, Sym] = {}
        for link in reversed(tree.links):
            ine = tree.inertials[link]
            c, inertia = ca.DM(ine.com), ca.DM(ine.inertia)
            force: Sym
            moment: Sym
            a_c = acc[link] + ca.cross(alpha[link], c) + ca.cross(w[link], ca.cross(w[link], c))
            force = ine.mass * a_c
            moment = (
                ca.mtimes(inertia, alpha[link]) + ca.cross(w[link], ca.mtimes(inertia, w[link])) + ca.cross(c, force)
            )
            for j in tree.children[link]:
                r, p = rel[j.child]
                fc = ca.mtimes(r, f[j.child])
                force = force + fc
                moment = moment + ca.mtimes(r, n[j.child]) + ca.cross(p, fc)
            f[link], n[link] = force, moment
        tau = [f[tree.root], n[tree.root]]
        for j in tree.moving:
            axis = ca.DM(j.axis)
            tau.append(ca.mtimes(axis.T, n[j.child] if j.kind != "prismatic" else f[j.child]))
        return ca.vertcat(*tau)

    def placements(self, q: ca.SX) -> dict[str, tuple[Sym, Sym]]:
        """World position and rotation of every link frame."""
        tree = self.tree
        out: dict[str, tuple[Sym, Sym]] = {tree.root: (q[0:3], quat_matrix(q[3:7]))}
        for j in tree.joints:
            p_par, r_par = out[j.parent]
            r, p, _, _ = self._joint_placement(j, q)
            out[j.child] = (p_par + ca.mtimes(r_par, p), ca.mtimes(r_par, r))
        return out

    def frame_pose(self, q: ca.SX, link: str) -> tuple[Sym, Sym]:
        """Position (3) and rotation (3x3) of ``link``'s frame in the world."""
        if link not in self.tree.inertials:
            raise KeyError(f"no link '{link}' (links: {', '.join(self.tree.links)})")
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
            raise ValueError("the URDF has no mass")
        acc_sum: Sym = ca.DM.zeros(3)
        for link, (p, r) in self.placements(q).items():
            ine = self.tree.inertials[link]
            if ine.mass > 0:
                acc_sum = acc_sum + ine.mass * (p + ca.mtimes(r, ca.DM(ine.com)))
        return acc_sum / total

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        """``M(q)``, column by column: the forces that unit accelerations from rest need without gravity."""
        zero = ca.SX.zeros(self.nv)
        cols = [self.rnea(q, zero, ca.DM(np.eye(self.nv)[:, k]), gravity=0.0) for k in range(self.nv)]
        m = ca.horzcat(*cols)
        return 0.5 * (m + m.T)  # symmetric by construction; averaging removes rounding asymmetry

    def bias_forces(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """``b(q, v)``: Coriolis, centrifugal and gravity forces."""
        return self.rnea(q, v, ca.SX.zeros(self.nv))
