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
#: :meth:`TreeDynamics.mass_matrix`: the depth from which a column jumps to the root frame, and the
#: share of the walk's operations the jump has to save to be chosen.
CRBA_JUMP = 4
CRBA_SAVING = 0.03


def _operations(y: ca.SX) -> int:
    """The operations the generated code spends on ``y`` from its symbols (common subexpressions once)."""
    f = ca.Function("ops", ca.symvar(y), [y], {"cse": True})
    return f.n_instructions() - f.nnz_in() - f.nnz_out()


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
    are the body's (all its links) about its frame's origin. ``turn0``: the angle a revolute joint's
    frame is turned about the joint's own axis before the joint moves (see :func:`fold_turn`), taken out
    of ``rot``.
    """

    joint: Joint | None
    parent: int
    rot: np.ndarray
    pos: np.ndarray
    mass: float
    first: np.ndarray
    inertia: np.ndarray
    turn0: float = 0.0


def fold_turn(rot: np.ndarray, joint: Joint) -> tuple[np.ndarray, float]:
    """``(rot, 0)``, or ``(I, angle)`` when ``rot`` turns only about the revolute ``joint``'s own axis.

    The joint's frame is then ``rot`` times the joint's rotation, two turns about one axis: one turn by
    the joint's angle plus ``angle``. Folded, every tree algorithm meets one rotation there instead of
    two, a constant one and the joint's (example-robot-data's g1 has four such joints, its knees and
    shoulder rolls); the bodies' frames are the same. A ``rot`` of quarter turns (entries 0 and +-1)
    stays: it costs nothing as it is.
    """
    if joint.kind == "prismatic":
        return rot, 0.0
    axis = sp.snap(joint.axis)
    quarter_turns = np.all(np.isin(rot, (-1.0, 0.0, 1.0)))  # already free: its products fold away
    if np.count_nonzero(axis) != 1 or quarter_turns or not np.allclose(rot @ axis, axis, rtol=0, atol=1e-12):
        return rot, 0.0
    sine = float(axis @ np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])) / 2
    angle = float(np.arctan2(sine, (np.trace(rot) - 1) / 2))
    turned = np.array(ca.evalf(sp.axis_rotation(axis, ca.DM(np.cos(angle)), ca.DM(np.sin(angle)))))
    if not np.allclose(turned, rot, rtol=0, atol=1e-12):
        return rot, 0.0
    return np.eye(3), angle


@dataclass(frozen=True)
class WholeBody:
    """:meth:`TreeDynamics.whole_body`'s terms at one state, world axes where not said: ``mass`` (``M``),
    ``bias`` (``b``), per link ``frames`` (position, rotation, ``J v``, ``Jdot v``) and ``jacobians``
    (6 x nv), and the CoM with its Jacobian, velocity and ``Jdot_com v``."""

    mass: Sym
    bias: Sym
    frames: dict[str, tuple[Sym, Sym, Sym, Sym]]
    jacobians: dict[str, ca.SX]
    com: Sym
    com_jacobian: Sym
    com_vel: Sym
    com_bias: Sym


def poses_in_bodies(tree: Tree) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each link's frame (rotation, origin) in its body's: the identity for a body's first link."""
    parent_joint = {j.child: j for j in tree.joints}
    pose: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for link in tree.links:
        j = parent_joint.get(link)
        if j is None or j.moves:
            pose[link] = (np.eye(3), np.zeros(3))
        else:
            r, p = pose[j.parent]
            pose[link] = (r @ rot_rpy_np(j.rpy), p + r @ j.xyz)
    return pose


def merge_bodies(tree: Tree) -> list[Body]:
    """The tree's bodies, the base first and every body after its parent."""
    groups = bodies(tree)
    head_of = {link: head for head, links in groups.items() for link in links}
    parent_joint = {j.child: j for j in tree.joints}
    pose = poses_in_bodies(tree)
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
            rot, turn0 = fold_turn(sp.snap(r @ rot_rpy_np(j.rpy)), j)
            out.append(Body(j, index[head_of[j.parent]], rot, p + r @ j.xyz, m, h, 0.5 * (i_o + i_o.T), turn0))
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
        #: whether :meth:`mass_matrix` takes the jumping form (decided on its first call)
        self._crba_jumps: bool | None = None
        in_body = poses_in_bodies(tree)
        #: each link's body (index into :attr:`bodies`), its frame's origin and rotation in the body's
        self._link_body = {
            link: (k, in_body[link][1], in_body[link][0])
            for k, links in enumerate(bodies(tree).values())
            for link in links
        }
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

    def _angle(self, k: int, q: Sym) -> Sym:
        """Body ``k``'s joint position, with its frame's own turn (:attr:`Body.turn0`) added."""
        b = self.bodies[k]
        assert b.joint is not None
        x = self._position(b.joint, q)
        return x + b.turn0 if b.turn0 else x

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
        # each value with its own (row, col): a pattern's nonzeros are in column order, which is not the
        # triplets' when a mimic joint follows a joint before an independent one
        return ca.DM.triplet(rows, cols, ca.DM(vals), self.nfull, self.nv)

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

    def placements(self, q: ca.SX) -> dict[str, tuple[Sym, Sym]]:
        """World position and rotation of every link frame (its body's placement, then its constant pose
        in the body)."""
        rot, origin = self._world_bodies(q)
        out: dict[str, tuple[Sym, Sym]] = {}
        for link, (k, offset, turn) in self._link_body.items():
            out[link] = (origin[k] + ca.mtimes(rot[k], ca.DM(offset)), ca.mtimes(rot[k], ca.DM(sp.snap(turn))))
        return out

    def frame_pose(self, q: ca.SX, link: str) -> tuple[Sym, Sym]:
        """Position (3) and rotation (3x3) of ``link``'s frame in the world."""
        if link not in self.tree.inertials:
            raise UnknownNameError(f"no link '{link}' (links: {', '.join(self.tree.links)})")
        return self.placements(q)[link]

    def frame_motion(self, q: ca.SX, v: Sym, link: str) -> tuple[Sym, Sym]:
        """``(J v, Jdot v)`` of ``link``'s frame: linear (of its origin) over angular, world-aligned axes."""
        frames, _ = self.motions(q, v, [link])
        return frames[link][2], frames[link][3]

    def motions(
        self, q: ca.SX, v: Sym, links: list[str]
    ) -> tuple[dict[str, tuple[Sym, Sym, Sym, Sym]], tuple[Sym, Sym, Sym]]:
        """One kinematics pass for many frames and the CoM.

        Returns per link ``(position, rotation, J v, Jdot v)`` (as :meth:`frame_motion`) and for the CoM
        ``(com, J_com v, Jdot_com v)``, all in world axes.
        """
        self._known(links)
        place = self._body_placements(q)
        rot, origin = self._world_bodies(q, place)
        # body frames: spatial velocity, and spatial acceleration at dv = 0 (no gravity)
        vel, bias = self._velocities(place, v)
        acc: list[sp.Motion] = [(ca.DM.zeros(3), ca.DM.zeros(3))]
        for k, b in enumerate(self.bodies[1:], start=1):
            acc.append(sp.add(place[k].motion_to_child(acc[b.parent]), bias[k]))
        lift = ca.DM.zeros(3)
        return self._frame_motions(rot, origin, vel, acc, lift, links), self._com_motion(rot, origin, vel, acc, lift)

    def whole_body(self, q: ca.SX, v: Sym, links: list[str]) -> WholeBody:
        """What a whole-body controller reads at one state, from one pass over the tree: ``M``, ``b``, the
        links' motions and Jacobians (as :meth:`motions` and :meth:`frame_jacobians`), and the CoM.

        The frames' ``Jdot v`` come from the bias forces' own accelerations (gravity, the base's upward
        acceleration there, taken off again in the world); on a floating base the CoM, its Jacobian and
        its ``Jdot v`` come from the base's rows of ``M`` and ``b`` (the whole robot's momentum and its
        rate), with no pass of their own.
        """
        self._known(links)
        place = self._body_placements(q)
        rot, origin = self._world_bodies(q, place)
        vel, bias = self._velocities(place, v)
        acc = self._accelerations(q, place, bias, None)
        b = self._newton_euler(place, vel, acc)
        m = self.mass_matrix(q)
        lift = ca.DM([0.0, 0.0, GRAVITY])
        frames = self._frame_motions(rot, origin, vel, acc, lift, links)
        jacobians = {link: self._jacobian(rot, origin, *self._point(rot, origin, link)) for link in links}
        if not self.floating:
            com, com_vel, com_bias = self._com_motion(rot, origin, vel, acc, lift)
            return WholeBody(m, b, frames, jacobians, com, self.com_jacobian(q), com_vel, com_bias)
        total = self._total_mass()
        r0 = rot[0]
        first = ca.vertcat(m[5, 1], m[3, 2], m[4, 0])  # M's base block is [[m 1, -h^], [h^, I]], h = m c
        j_com = ca.mtimes(r0, m[0:3, :]) / total
        com_bias = ca.mtimes(r0, b[0:3]) / total - lift
        return WholeBody(
            m, b, frames, jacobians, origin[0] + ca.mtimes(r0, first) / total, j_com, ca.mtimes(j_com, v), com_bias
        )

    def _known(self, links: list[str]) -> None:
        unknown = [link for link in links if link not in self._link_body]
        if unknown:
            raise UnknownNameError(f"no link '{unknown[0]}' (links: {', '.join(self.tree.links)})")

    def _point(self, rot: list[Sym], origin: list[Sym], link: str) -> tuple[int, Sym]:
        """``link``'s body and its frame's origin in the world."""
        k, offset, _ = self._link_body[link]
        return k, origin[k] + ca.mtimes(rot[k], ca.DM(offset))

    def _frame_motions(
        self,
        rot: list[Sym],
        origin: list[Sym],
        vel: list[sp.Motion],
        acc: list[sp.Motion],
        lift: Sym,
        links: list[str],
    ) -> dict[str, tuple[Sym, Sym, Sym, Sym]]:
        """Per link ``(position, rotation, J v, Jdot v)`` in world axes from the bodies' velocities and
        accelerations (body frames; ``acc`` holding the world acceleration ``lift`` on every body)."""
        frames: dict[str, tuple[Sym, Sym, Sym, Sym]] = {}
        for link in links:
            k, offset, turn = self._link_body[link]
            (w, v_o), (alpha, a_o) = vel[k], acc[k]
            d = ca.DM(offset)
            v_d = v_o + sp.cross(w, d)  # the link origin's velocity and classical acceleration, body axes
            a_d = a_o + sp.cross(alpha, d) + sp.cross(w, v_d)
            frames[link] = (
                origin[k] + ca.mtimes(rot[k], d),
                ca.mtimes(rot[k], ca.DM(sp.snap(turn))),
                ca.vertcat(ca.mtimes(rot[k], v_d), ca.mtimes(rot[k], w)),
                ca.vertcat(ca.mtimes(rot[k], a_d) - lift, ca.mtimes(rot[k], alpha)),
            )
        return frames

    def _com_motion(
        self, rot: list[Sym], origin: list[Sym], vel: list[sp.Motion], acc: list[sp.Motion], lift: Sym
    ) -> tuple[Sym, Sym, Sym]:
        """``(com, J_com v, Jdot_com v)`` in the world from the bodies' motions (as :meth:`_frame_motions`)."""
        total = self._total_mass()
        c_sum: Sym = ca.DM.zeros(3)
        v_sum: Sym = ca.DM.zeros(3)
        a_sum: Sym = ca.DM.zeros(3)
        for k, b in enumerate(self.bodies):
            if b.mass <= 0:
                continue
            (w, v_o), (alpha, a_o) = vel[k], acc[k]
            h = ca.DM(b.first)  # m c, body axes
            momentum = b.mass * v_o + sp.cross(w, h)
            c_sum = c_sum + b.mass * origin[k] + ca.mtimes(rot[k], h)
            v_sum = v_sum + ca.mtimes(rot[k], momentum)
            a_sum = a_sum + ca.mtimes(rot[k], b.mass * a_o + sp.cross(alpha, h) + sp.cross(w, momentum))
        return c_sum / total, v_sum / total, a_sum / total - lift

    def frame_jacobian(self, q: ca.SX, link: str) -> ca.SX:
        """6 x nv Jacobian of ``link``'s frame (linear over angular, world-aligned axes)."""
        return self.frame_jacobians(q, [link])[link]

    def _world_bodies(self, q: ca.SX, place: list[sp.Placement] | None = None) -> tuple[list[Sym], list[Sym]]:
        """Each body's rotation and origin in the world (from its placements ``place`` at ``q``, when
        the caller has them)."""
        p0, r0 = self._base_pose(q)
        return self._root_placements(self._body_placements(q) if place is None else place, (r0, p0))

    def _columns(self, rot: list[Sym], origin: list[Sym], k: int, point: Sym) -> dict[int, tuple[Sym, Sym]]:
        """The full coordinates' columns ``(linear, angular)`` of the velocity of ``point`` (world), carried
        by body ``k``: one per joint from ``k`` up to the root."""
        out: dict[int, tuple[Sym, Sym]] = {}
        while k > 0:
            w, v = self._subspace(k)
            axis = ca.mtimes(rot[k], w if v.is_zero() else v)
            out[self._col(k)] = (axis, ca.DM.zeros(3)) if w.is_zero() else (sp.cross(axis, point - origin[k]), axis)
            k = self.bodies[k].parent
        return out

    def _jacobian(self, rot: list[Sym], origin: list[Sym], k: int, point: Sym) -> ca.SX:
        """6 x nv: the velocity (linear over angular, world axes) of ``point`` carried by body ``k``."""
        jac = ca.SX.zeros(6, self.nfull)
        if self.floating:  # v's base entries are in the base frame
            r0 = rot[0]
            jac[0:3, 0:3] = r0
            jac[0:3, 3:6] = -ca.mtimes(skew(point - origin[0]), r0)
            jac[3:6, 3:6] = r0
        for c, (lin, ang) in self._columns(rot, origin, k, point).items():
            jac[0:3, c] = lin
            jac[3:6, c] = ang
        return ca.mtimes(jac, self._fold()) if self._mimics else jac

    def frame_jacobians(self, q: ca.SX, links: list[str]) -> dict[str, ca.SX]:
        """:meth:`frame_jacobian` of many links from one pass over the bodies, each column written out
        (a joint's axis in the world crossed with its lever arm) rather than differentiated."""
        self._known(links)
        rot, origin = self._world_bodies(q)
        return {link: self._jacobian(rot, origin, *self._point(rot, origin, link)) for link in links}

    def com_jacobian(self, q: ca.SX) -> ca.SX:
        """3 x nv Jacobian of the centre of mass: each joint's column is its axis crossed with the lever
        arm to the CoM of the bodies it carries, weighted by their share of the mass."""
        total = self._total_mass()
        rot, origin = self._world_bodies(q)
        nb = len(self.bodies)
        mass = [b.mass for b in self.bodies]
        moment = self._moments(rot, origin)
        for k in range(nb - 1, 0, -1):  # each body's subtree: mass and first moment (world)
            parent = self.bodies[k].parent
            mass[parent] += mass[k]
            moment[parent] = moment[parent] + moment[k]
        jac = ca.SX.zeros(3, self.nfull)
        if self.floating:
            r0 = rot[0]
            jac[:, 0:3] = r0
            jac[:, 3:6] = -ca.mtimes(skew(moment[0] / total - origin[0]), r0)
        for k in range(1, nb):
            w, v = self._subspace(k)
            axis = ca.mtimes(rot[k], w if v.is_zero() else v)
            arm = moment[k] - mass[k] * origin[k]
            jac[:, self._col(k)] = mass[k] / total * axis if w.is_zero() else sp.cross(axis, arm) / total
        return ca.mtimes(jac, self._fold()) if self._mimics else jac

    def com(self, q: ca.SX) -> Sym:
        """Centre of mass in the world."""
        rot, origin = self._world_bodies(q)
        return sum(self._moments(rot, origin), ca.DM.zeros(3)) / self._total_mass()

    def _total_mass(self) -> float:
        total = sum(b.mass for b in self.bodies)
        if total <= 0:
            raise BadValueError("the URDF has no mass")
        return total

    def _moments(self, rot: list[Sym], origin: list[Sym]) -> list[Sym]:
        """Each body's first moment of mass about the world's origin (``m`` times its CoM)."""
        return [b.mass * origin[k] + ca.mtimes(rot[k], ca.DM(b.first)) for k, b in enumerate(self.bodies)]

    # --- tree algorithms over the bodies (spatial vectors in body frames) ----------------------

    def _body_placements(self, q: ca.SX) -> list[sp.Placement]:
        """Each body's frame in its parent's at ``q`` (index 0, the base, is a placeholder)."""
        out = [sp.Placement(np.eye(3), np.zeros(3))]
        for k, b in enumerate(self.bodies[1:], start=1):
            j = b.joint
            assert j is not None
            angle = self._angle(k, q)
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

    def rnea(self, q: ca.SX, v: Sym, dv: Sym | None) -> ca.SX:
        """Generalised forces ``tau`` for the motion ``(q, v, dv)`` (recursive Newton-Euler over the bodies;
        ``dv = None``: zero)."""
        place = self._body_placements(q)
        vel, bias = self._velocities(place, v)
        return self._newton_euler(place, vel, self._accelerations(q, place, bias, dv))

    def _accelerations(
        self, q: ca.SX, place: list[sp.Placement], bias: list[sp.Motion], dv: Sym | None
    ) -> list[sp.Motion]:
        """Each body's acceleration at ``dv`` (``None``: zero), gravity as the base's upward acceleration,
        in its frame."""
        base = (ca.DM.zeros(3), self._gravity(q))
        acc: list[sp.Motion] = [base if dv is None else sp.add(self._base_motion(dv), base)]
        for k, b in enumerate(self.bodies[1:], start=1):
            assert b.joint is not None
            a = place[k].motion_to_child(acc[b.parent])
            if dv is not None:
                a = sp.add(a, sp.scale(self._subspace(k), self._rate(b.joint, dv)))
            acc.append(sp.add(a, bias[k]))
        return acc

    def _newton_euler(self, place: list[sp.Placement], vel: list[sp.Motion], acc: list[sp.Motion]) -> ca.SX:
        """``tau`` from the bodies' velocities and accelerations: each body's force, summed to the root."""
        force: list[sp.Force] = []
        for k in range(len(self.bodies)):
            inertia = self._inertia(k)
            force.append(sp.body_force(inertia, vel[k], acc[k]))
        tau: list[Sym] = [ca.SX(0)] * self.nfull
        for k in range(len(self.bodies) - 1, 0, -1):
            tau[self._col(k)] = sp.pair(self._subspace(k), force[k])
            parent = self.bodies[k].parent
            force[parent] = place[k].force_to_parent(force[k], force[parent])
        if self.floating:
            n0, f0 = force[0]
            tau[0:6] = [f0[0], f0[1], f0[2], n0[0], n0[1], n0[2]]
        return self._reduce(ca.vertcat(*tau))

    def mass_matrix(self, q: ca.SX) -> ca.SX:
        """``M(q)`` by the composite-rigid-body algorithm, in the form that costs fewer operations for this
        tree (:data:`CRBA_JUMP`, :data:`CRBA_SAVING`).

        Each column is the force ``F_k = I^c_k S_k`` of a body's composite inertia moved by its joint, paired
        with the motion subspace of every ancestor. It can walk up to the root, moved to each ancestor's
        frame in turn (one force transform per ancestor), or jump there at once and meet the ancestors'
        subspaces expressed in the root frame (one transform per column and one six-term dot per
        ancestor, after one root placement per body). A shallow tree is cheaper walked, a deep chain
        jumped; the columns of depth ``jump`` and more jump.
        """
        if self._crba_jumps is None:  # a property of the tree: decided once, on the first q
            deepest = max((self._depth(k) for k in range(1, len(self.bodies))), default=0)
            # equal counts are not equal times (g1: 0.3 % fewer operations jumping, and slower): the
            # walk stays unless jumping saves a clear share
            self._crba_jumps = deepest >= CRBA_JUMP and _operations(self._crba(q, CRBA_JUMP)) <= (
                1.0 - CRBA_SAVING
            ) * _operations(self._crba(q, 0))
        return self._crba(q, CRBA_JUMP if self._crba_jumps else 0)

    def _depth(self, k: int) -> int:
        """How many joints body ``k``'s joint has above it (0: its parent is the root)."""
        depth, at = 0, self.bodies[k].parent
        while at > 0:
            depth, at = depth + 1, self.bodies[at].parent
        return depth

    def _root_placements(
        self, place: list[sp.Placement], root: tuple[Sym, Sym] | None = None
    ) -> tuple[list[Sym], list[Sym]]:
        """Each body's rotation and origin in the root body's frame (or, given the root's ``(rotation,
        origin)`` in the world, in the world's)."""
        rot: list[Sym] = [ca.DM.eye(3) if root is None else root[0]]
        origin: list[Sym] = [ca.DM.zeros(3) if root is None else root[1]]
        for k, b in enumerate(self.bodies[1:], start=1):
            x = place[k]
            r_par = ca.mtimes(rot[b.parent], ca.DM(x.rot))
            at = ca.DM(x.pos) if x.slide is None else ca.DM(x.pos) + ca.mtimes(ca.DM(x.rot), x.slide)
            origin.append(origin[b.parent] + ca.mtimes(rot[b.parent], at))
            rot.append(r_par if x.turn is None else ca.mtimes(r_par, x.turn))
        return rot, origin

    def _crba(self, q: ca.SX, jump: int) -> ca.SX:
        """The composite-rigid-body algorithm; columns of depth ``jump`` and more move to the root frame
        at once (``jump = 0``: never)."""
        place = self._body_placements(q)
        nb = len(self.bodies)
        jumps = [jump > 0 and k > 0 and self._depth(k) >= jump for k in range(nb)]
        if any(jumps):
            rot, origin = self._root_placements(place)
            # each joint's motion subspace in the root frame: (w, v) at the root's origin
            s_root: list[sp.Motion | None] = [None]
            for k in range(1, nb):
                w, v = self._subspace(k)
                w0, v0 = ca.mtimes(rot[k], w), ca.mtimes(rot[k], v)
                s_root.append((w0, v0 + sp.cross(origin[k], w0)))
        comp: list[sp.Inertia] = [self._inertia(k) for k in range(nb)]
        m = ca.SX.zeros(self.nfull, self.nfull)
        for k in range(nb - 1, 0, -1):
            col = self._col(k)
            s = self._subspace(k)
            f = sp.inertia_times(comp[k], s)
            m[col, col] = sp.pair(s, f)
            at = k
            if jumps[k]:
                fl = ca.mtimes(rot[k], f[1])
                f = ca.mtimes(rot[k], f[0]) + sp.cross(origin[k], fl), fl
                at = self.bodies[k].parent
                while at != 0:
                    s_at = s_root[at]
                    assert s_at is not None
                    m[self._col(at), col] = m[col, self._col(at)] = sp.pair(s_at, f)
                    at = self.bodies[at].parent
            else:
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
        return self.rnea(q, v, None)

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
            reduced[k] = sp.without_axis(sp.outer_update(art[k], big_u[k], d_inv[k]), s)
            parent = self.bodies[k].parent
            if parent or self.floating:
                art[parent] = sp.add3(art[parent], place[k].articulated_to_parent(reduced[k]))
        aba = _Articulated(self, place, art, big_u, d_inv, reduced, bias)
        joint_tau: list[Sym] = [ca.SX(0)] * nb
        for k, b in enumerate(self.bodies[1:], start=1):
            assert b.joint is not None
            if b.joint.mimic is None:
                joint_tau[k] = tau[self.base_nv + self._index[b.joint.name]]
        p_a = [sp.body_force(self._inertia(k), vel[k]) for k in range(nb)]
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
            angle = self._angle(k, q)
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
        force = [sp.cross_force(vel[k], mom[k], sp.inertia_times(comp[k], acc[k])) for k in range(nb)]
        rate = [sp.inertia_rate(comp[k], vel[k]) for k in range(nb)]
        d_q = ca.SX.zeros(self.nfull, self.nfull)
        d_v = ca.SX.zeros(self.nfull, self.nfull)

        def rate_times(k: int, m: sp.Motion) -> tuple[sp.Force, sp.Force]:
            # (D m, D^T m) with D = (the subtree's inertia rate, symmetric) + (m -> m x* momentum,
            # antisymmetric)
            sym = sp.matrix_times(rate[k], m)
            return sp.cross_force(m, mom[k], sym), sp.cross_force((-m[0], -m[1]), mom[k], sym)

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
                        d_q[row, col] = sp.pair(d_vq[at][c2], psi_v, sp.pair(d_aq[at][c2], psi_a))
                        d_v[row, col] = sp.pair(s2, psi_v, sp.pair(d_av[at][c2], psi_a))
                if k == 0:
                    continue
                # the ancestors' rows for this column: their fixed S against the subtree's change
                phi_q = sp.cross_force(s, force[k], sp.inertia_times(comp[k], d_aq[k][c], rate_times(k, d_vq[k][c])[0]))
                phi_v = sp.inertia_times(comp[k], d_av[k][c], d_s)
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
