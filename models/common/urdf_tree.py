"""A URDF robot as a kinematic tree: links with inertials, joints with placements, axes and mimic rules.

The types the parser (:mod:`models.common.urdf`) makes, the checks (:mod:`models.common.inertia`) read
and the dynamics (:mod:`models.common.rbd`) walk, with the two questions all of them ask: which links
are fixed together into one rigid body, and where each link sits at ``q = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from base.errors import RoughgenError
from models.common.linalg import rot_rpy_np

#: What the base of a robot is: bolted to the world, or free in it (six more coordinates).
BASES = ("fixed", "floating")


class URDFError(RoughgenError, ValueError):
    """A URDF that cannot be turned into a kinematic tree, with the element at fault."""


@dataclass(frozen=True)
class Inertial:
    mass: float
    com: np.ndarray  # (3,) in the link frame
    inertia: np.ndarray  # (3, 3) about the CoM, in the link frame


@dataclass(frozen=True)
class Mimic:
    """A joint that follows another: ``q = multiplier * q_joint + offset`` (resolved to an independent joint)."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    effort: float | None = None
    lower: float | None = None  # position limits (revolute and prismatic joints)
    upper: float | None = None
    mimic: Mimic | None = None

    @property
    def moves(self) -> bool:
        return self.kind != "fixed"


@dataclass(frozen=True)
class Mend:
    """A body's inertia moved to the nearest physical one: its principal moments about its centre of mass
    before and after, the change made to the inertia of ``link`` (the body's most massive link)."""

    body: str
    link: str
    before: np.ndarray
    after: np.ndarray

    def line(self) -> str:
        def show(x: np.ndarray) -> str:
            return "[" + ", ".join(f"{v:.6g}" for v in x) + "]"

        where = f"link '{self.body}'" + (f" (changed on link '{self.link}')" if self.link != self.body else "")
        return f"{where}: principal moments {show(self.before)} -> {show(self.after)} kg m^2"


@dataclass(frozen=True)
class Tree:
    """Links in depth-first order from the root; ``joints[k]`` carries ``links[k + 1]``.

    ``base`` says whether the root is bolted to the world or floats, ``base_why`` why (given, or read
    off the root); ``notes`` are findings the checks let pass, ``mends`` the inertias they mended.
    """

    name: str
    root: str
    links: tuple[str, ...]
    inertials: dict[str, Inertial]
    joints: tuple[Joint, ...]
    children: dict[str, tuple[Joint, ...]] = field(default_factory=dict)
    base: str = "floating"
    base_why: str = "given"
    notes: tuple[str, ...] = ()
    mends: tuple[Mend, ...] = ()

    @property
    def moving(self) -> tuple[Joint, ...]:
        """The joints with a degree of freedom, in tree order (mimic joints among them)."""
        return tuple(j for j in self.joints if j.moves)

    @property
    def independent(self) -> tuple[Joint, ...]:
        """The moving joints that follow no other, in tree order: the joint part of ``q`` and ``v``."""
        return tuple(j for j in self.joints if j.moves and j.mimic is None)

    @property
    def floating(self) -> bool:
        return self.base == "floating"


def bodies(tree: Tree) -> dict[str, list[str]]:
    """The links fixed together, by the body's first link (the root or a moving joint's child), in tree order."""
    parent_joint = {j.child: j for j in tree.joints}
    head_of: dict[str, str] = {}
    out: dict[str, list[str]] = {}
    for link in tree.links:
        j = parent_joint.get(link)
        head = link if j is None or j.moves else head_of[j.parent]
        head_of[link] = head
        out.setdefault(head, []).append(link)
    return out


def turn(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def link_poses(tree: Tree, values: dict[str, float] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Rotation and origin of every link frame in the root's, each moving joint at ``values`` (default 0;
    a mimic joint follows its rule)."""
    values = values or {}
    out = {tree.root: (np.eye(3), np.zeros(3))}
    for j in tree.joints:
        r_par, p_par = out[j.parent]
        r, p = r_par @ rot_rpy_np(j.rpy), p_par + r_par @ j.xyz
        x = values.get(j.mimic.joint if j.mimic else j.name, 0.0)
        x = j.mimic.multiplier * x + j.mimic.offset if j.mimic else x
        if j.kind == "prismatic":
            p = p + r @ j.axis * x
        elif j.moves:
            r = r @ turn(j.axis, x)
        out[j.child] = (r, p)
    return out


def zero_poses(tree: Tree) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Rotation and origin of every link frame in the root's, every joint at 0 (mimic offsets aside)."""
    return link_poses(tree)


def placed(ine: Inertial, rot: np.ndarray, origin: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """A link's mass, first moment and inertia about a frame's origin, the link's frame at
    ``(rot, origin)`` in it."""
    c = origin + rot @ ine.com
    return ine.mass, ine.mass * c, rot @ ine.inertia @ rot.T + ine.mass * (c @ c * np.eye(3) - np.outer(c, c))
