"""Spatial algebra on symbolic 3-vectors for the tree algorithms of :mod:`models.common.rbd`.

Motion vectors are pairs ``(w, v)`` (angular, linear at the frame's origin), force vectors pairs
``(n, f)`` (moment about the origin, force), rigid-body inertias triples ``(m, h, I)`` (mass, first
moment ``m c``, rotational inertia about the origin, all in the frame's axes). Each joint's placement
is applied in two steps, the joint's own motion (a rotation about its axis, or a slide along it) and
then the constant pose of its frame in the parent's, so that a unit axis and a URDF's usual
quarter-turn rotations cost nothing once CasADi folds the zeros and ones away.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.common.linalg import Sym, skew

#: Constants this close to 0 or +-1 are taken as exactly that (a quarter turn's cosine is 6e-17).
SNAP = 1e-12

Motion = tuple[Sym, Sym]
Force = tuple[Sym, Sym]
Inertia = tuple[Sym, Sym, Sym]


def snap(a: np.ndarray) -> np.ndarray:
    """``a`` with entries within :data:`SNAP` of 0, 1 or -1 replaced by them."""
    out = np.array(a, dtype=float)
    for target in (0.0, 1.0, -1.0):
        out[np.abs(out - target) < SNAP] = target
    return out


def cross(a: Sym, b: Sym, onto: Sym | None = None) -> Sym:
    """``a x b``, or ``onto + a x b`` written as one chain of products (each sum takes a product, so
    that the compiler can fuse every one into a multiply-add)."""
    if onto is None:
        return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    return ca.vertcat(
        (onto[0] + a[1] * b[2]) - a[2] * b[1],
        (onto[1] + a[2] * b[0]) - a[0] * b[2],
        (onto[2] + a[0] * b[1]) - a[1] * b[0],
    )


def times(m: Sym, x: Sym, onto: Sym | None = None) -> Sym:
    """``m x`` (3 x 3 by 3), or ``onto + m x`` as one chain of products (see :func:`cross`)."""
    if onto is None:
        return ca.mtimes(m, x)
    return ca.vertcat(*(((onto[i] + m[i, 0] * x[0]) + m[i, 1] * x[1]) + m[i, 2] * x[2] for i in range(3)))


def dot(a: Sym, b: Sym, onto: Sym | None = None) -> Sym:
    """``a . b``, or ``onto + a . b``, as one chain of products (see :func:`cross`)."""
    first = a[0] * b[0] if onto is None else onto + a[0] * b[0]
    return (first + a[1] * b[1]) + a[2] * b[2]


def axis_rotation(axis: np.ndarray, c: Sym, s: Sym) -> ca.SX:
    """The rotation by the angle with cosine ``c`` and sine ``s`` about the unit ``axis``.

    About a coordinate axis (either sign) it is written out, so that its zeros and ones stay exact.
    """
    k = snap(axis)
    if np.count_nonzero(k) == 1:
        i = int(np.flatnonzero(k)[0])
        s = s * float(k[i])
        j, l = (i + 1) % 3, (i + 2) % 3
        r = ca.SX.eye(3)
        r[j, j], r[j, l], r[l, j], r[l, l] = c, -s, s, c
        return r
    kk = ca.DM(k)
    skew = ca.DM([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return c * ca.SX.eye(3) + s * skew + (1 - c) * ca.mtimes(kk, kk.T)


def rotate_inertia(r: Sym, i_o: Sym) -> ca.SX:
    """``R I R^T`` for symmetric ``I``, each of the six distinct entries computed once."""
    t = ca.mtimes(i_o, r.T)
    out = ca.SX.zeros(3, 3)
    for a in range(3):
        for b in range(a, 3):
            out[a, b] = dot(r[a, :].T, t[:, b])
            out[b, a] = out[a, b]
    return out


def shift_inertia(inertia: Inertia, p: Sym) -> Inertia:
    """The inertia of a body whose frame sits at ``p`` (same axes) in the new frame."""
    m, h, i_o = inertia
    hp = dot(h, p)
    pp = dot(p, p)
    out = ca.SX.zeros(3, 3)
    for a in range(3):
        for b in range(a, 3):
            e = -h[a] * p[b] - p[a] * h[b] - m * p[a] * p[b]
            if a == b:
                e = e + 2 * hp + m * pp
            out[a, b] = i_o[a, b] + e
            out[b, a] = out[a, b]
    return m, h + m * p, out


def inertia_times(inertia: Inertia, motion: Motion, onto: Force | None = None) -> Force:
    """The momentum ``I v`` of the motion ``(w, v)`` (``onto`` plus it, as one chain of products)."""
    m, h, i_o = inertia
    w, v = motion
    n0, f0 = (None, m * v) if onto is None else (onto[0], onto[1] + m * v)
    return cross(h, v, times(i_o, w, n0)), cross(w, h, f0)


def body_force(inertia: Inertia, vel: Motion, acc: Motion | None = None) -> Force:
    """The force ``I a + v x* (I v)`` that moves a rigid body of constant inertia at the velocity
    ``vel = (w, v)`` and the acceleration ``acc = (alpha, a)`` (``None``: zero, the velocity's own term).

    Written about the centre of mass ``c``, with ``I_c`` the rotational inertia there and ``l = m v + w x
    m c`` the momentum: ``f = m a + alpha x m c + w x l`` and ``n = I_c alpha + w x I_c w + c x f``.
    ``v x l`` is ``(w x m c) x l`` there (``v x m v`` is zero), and the moments of ``I a`` and of the
    velocity's term about the origin meet in one ``c x f``: 96 operations a body where
    ``cross_force(vel, I v, I a)`` takes 120. The inertia is a body's own, known at generation (``DM``);
    a massless body, which has no centre of mass, takes the origin form.
    """
    m, h, i_o = inertia
    if float(m) <= 0:
        return cross_force(vel, inertia_times(inertia, vel), None if acc is None else inertia_times(inertia, acc))
    mass, first = float(m), np.ravel(np.array(h))
    c = first / mass
    i_c = ca.DM(snap(np.array(i_o) - mass * (float(c @ c) * np.eye(3) - np.outer(c, c))))
    w, v = vel
    linear = cross(w, h, mass * v)
    f = cross(w, linear, None if acc is None else cross(acc[0], h, mass * acc[1]))
    n = cross(w, times(i_c, w), None if acc is None else times(i_c, acc[0]))
    return cross(ca.DM(snap(c)), f, n), f


def cross_motion(a: Motion, b: Motion) -> Motion:
    """``a x b`` for two motions."""
    return cross(a[0], b[0]), cross(a[1], b[0], cross(a[0], b[1]))


def cross_force(a: Motion, f: Force, onto: Force | None = None) -> Force:
    """``a x* f``: the rate of a force vector carried by the motion ``a`` (``onto + a x* f``: as one
    chain of products)."""
    n0, f0 = (None, None) if onto is None else onto
    return cross(a[1], f[1], cross(a[0], f[0], n0)), cross(a[0], f[1], f0)


def add(a: tuple[Sym, Sym], b: tuple[Sym, Sym]) -> tuple[Sym, Sym]:
    return a[0] + b[0], a[1] + b[1]


def scale(a: tuple[Sym, Sym], x: Sym) -> tuple[Sym, Sym]:
    """A motion or a force times the scalar ``x``."""
    return a[0] * x, a[1] * x


def pair(m: Motion, f: Force, onto: Sym | None = None) -> Sym:
    """The power ``m . f`` of a force on a motion (``onto`` plus it), as one chain of products: six
    multiply-adds, where two dot products and their sum leave one add alone."""
    return dot(m[1], f[1], dot(m[0], f[0], onto))


def place_inertia(inertia: Inertia, r: Sym, p: Sym) -> Inertia:
    """The inertia of a body whose frame has axes ``r`` and origin ``p`` in the new frame."""
    m, h, i_o = inertia
    return shift_inertia((m, ca.mtimes(r, h), rotate_inertia(r, i_o)), p)


def inertia_rate(inertia: Inertia, motion: Motion) -> ca.SX:
    """``v x* I - I v x`` (6 x 6, symmetric, rows and columns in (w, v) order): how an inertia given in a
    fixed frame changes while its body moves with ``v``."""
    m, h, i_o = inertia
    w, v = motion
    wx, vx, hx = skew(w), skew(v), skew(h)
    # P = v x* I = [[wx, vx], [0, wx]] [[I_o, hx], [hx^T, m]]; the rate is P + P^T
    top = ca.horzcat(ca.mtimes(wx, i_o) + ca.mtimes(vx, hx.T), ca.mtimes(wx, hx) + m * vx)
    bottom = ca.horzcat(ca.mtimes(wx, hx.T), m * wx)
    p = ca.vertcat(top, bottom)
    out = ca.SX.zeros(6, 6)
    for a in range(6):
        for b in range(a, 6):
            out[a, b] = out[b, a] = p[a, b] + p[b, a]
    return out


def matrix_times(x: Sym, motion: Motion) -> Force:
    """A 6 x 6 matrix (in (w, v) order) applied to a motion."""
    y = ca.mtimes(x, ca.vertcat(motion[0], motion[1]))
    return y[0:3], y[3:6]


#: An articulated-body inertia ``(A, B, C)``: the force ``(A w + B v, B^T w + C v)`` a motion ``(w, v)``
#: meets, ``A`` and ``C`` symmetric.
Articulated = tuple[Sym, Sym, Sym]


def articulated(inertia: Inertia) -> Articulated:
    """A rigid body's inertia as an articulated one."""
    m, h, i_o = inertia
    return i_o, skew(h), m * ca.SX.eye(3)


def articulated_times(a: Articulated, motion: Motion) -> Force:
    big_a, big_b, big_c = a
    w, v = motion
    return ca.mtimes(big_a, w) + ca.mtimes(big_b, v), ca.mtimes(big_b.T, w) + ca.mtimes(big_c, v)


def rotate_articulated(r: Sym, a: Articulated) -> Articulated:
    big_a, big_b, big_c = a
    return rotate_inertia(r, big_a), ca.mtimes(r, ca.mtimes(big_b, r.T)), rotate_inertia(r, big_c)


def _symmetric(x: ca.SX) -> ca.SX:
    """``x`` whose lower triangle is known to mirror the upper: the upper triangle, mirrored."""
    out = ca.SX.zeros(3, 3)
    for a in range(3):
        for b in range(a, 3):
            out[a, b] = out[b, a] = x[a, b]
    return out


def shift_articulated(a: Articulated, p: Sym) -> Articulated:
    """An articulated inertia whose frame sits at ``p`` (same axes) in the new frame."""
    big_a, big_b, big_c = a
    px = skew(p)
    pb = ca.mtimes(px, big_b.T)
    pc = ca.mtimes(px, big_c)
    new_a = big_a + _symmetric(pb + pb.T - ca.mtimes(pc, px))
    return new_a, big_b + pc, big_c


def outer_update(a: Articulated, u: Force, d_inv: Sym) -> Articulated:
    """``a - U U^T / D`` for the force ``U = (n, f)``."""
    big_a, big_b, big_c = a
    n, f = u
    return (
        _symmetric(big_a - ca.mtimes(n, n.T) * d_inv),
        big_b - ca.mtimes(n, f.T) * d_inv,
        _symmetric(big_c - ca.mtimes(f, f.T) * d_inv),
    )


def without_axis(a: Articulated, motion: Motion) -> Articulated:
    """``a`` (an articulated inertia ``IA - U U^T / D`` after :func:`outer_update` with ``U = IA S``)
    with the rows and columns along its joint's subspace ``S`` exactly zero, when ``S`` is one axis
    (``motion``: a unit vector along a body axis, angular or linear).

    Those entries are zero in exact arithmetic (``(IA - U U^T / D) S = U - U (S^T U) / D = 0``) but
    left as ``x - x * x / x``, they are computed, rotated, shifted and summed into the parent like
    the others: a revolute joint's inertia passed to its parent has 15 of its 21 entries left, and
    each product with a zero drops (in the articulated-body algorithm, 1 to 1.6 % of the operations
    on the bench's robots). Any other subspace: ``a`` as it is.
    """
    w, v = (np.asarray(ca.DM(x)).ravel() for x in motion)
    axes = [(0, int(i)) for i in np.flatnonzero(w)] + [(1, int(i)) for i in np.flatnonzero(v)]
    if len(axes) != 1 or abs(float((w, v)[axes[0][0]][axes[0][1]])) != 1.0:
        return a
    (part, i), (big_a, big_b, big_c) = axes[0], (ca.SX(x) for x in a)
    if part == 0:  # angular: A's row and column, B's row
        big_a[i, :] = 0
        big_a[:, i] = 0
        big_b[i, :] = 0
    else:  # linear: B's column, C's row and column
        big_b[:, i] = 0
        big_c[i, :] = 0
        big_c[:, i] = 0
    return big_a, big_b, big_c


def add3(a: tuple[Sym, Sym, Sym], b: tuple[Sym, Sym, Sym]) -> tuple[Sym, Sym, Sym]:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@dataclass(frozen=True)
class Placement:
    """A body frame in its parent's: ``x_parent = R (J(q) x) + p`` with ``J`` the joint's own motion.

    ``rot``/``pos`` are the constant pose of the joint frame; ``turn`` the joint's rotation (revolute)
    or ``None``; ``slide`` its displacement in the joint frame (prismatic) or ``None``.
    """

    rot: np.ndarray
    pos: np.ndarray
    turn: ca.SX | None = None
    slide: Sym | None = None

    def _const_rot_t(self, x: Sym) -> Sym:
        return ca.mtimes(ca.DM(self.rot.T), x)

    def motion_to_child(self, m: Motion) -> Motion:
        """A motion given in the parent's frame, in the child's."""
        p = ca.DM(self.pos)
        w = self._const_rot_t(m[0])
        v = self._const_rot_t(cross(m[0], p, m[1]))
        if self.slide is not None:
            v = v + cross(w, self.slide)
        if self.turn is not None:
            w, v = ca.mtimes(self.turn.T, w), ca.mtimes(self.turn.T, v)
        return w, v

    def force_to_parent(self, f: Force, onto: Force | None = None) -> Force:
        """A force given in the child's frame, in the parent's (``onto`` plus it, as one chain of
        products)."""
        n, fl = f
        if self.turn is not None:
            n, fl = ca.mtimes(self.turn, n), ca.mtimes(self.turn, fl)
        if self.slide is not None:
            n = cross(self.slide, fl, n)
        rot = ca.DM(self.rot)
        fl_r = times(rot, fl)
        n_r = times(rot, n, None if onto is None else onto[0])
        return cross(ca.DM(self.pos), fl_r, n_r), fl_r if onto is None else fl_r + onto[1]

    def articulated_to_parent(self, a: Articulated) -> Articulated:
        """An articulated inertia given in the child's frame, in the parent's."""
        if self.turn is not None:
            a = rotate_articulated(self.turn, a)
        if self.slide is not None:
            a = shift_articulated(a, self.slide)
        return shift_articulated(rotate_articulated(ca.DM(self.rot), a), ca.DM(self.pos))

    def inertia_to_parent(self, inertia: Inertia) -> Inertia:
        """A body's inertia given in the child's frame, in the parent's."""
        m, h, i_o = inertia
        if self.turn is not None:
            h, i_o = ca.mtimes(self.turn, h), rotate_inertia(self.turn, i_o)
        if self.slide is not None:
            m, h, i_o = shift_inertia((m, h, i_o), self.slide)
        return place_inertia((m, h, i_o), ca.DM(self.rot), ca.DM(self.pos))
