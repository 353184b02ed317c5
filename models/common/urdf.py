"""A URDF tree for symbolic dynamics: links with inertials, joints with their placements and axes.

Meshes, visuals, collisions and velocity limits are ignored. Problems (malformed XML, a
missing parent or child, a cycle, two roots, an unknown joint type, two joints with one name, a
``<mimic>`` joint, a bad number) raise one :class:`URDFError` that names the element.

The inertials are checked per rigid body, a *body* being a link with every link fixed to it (as
Pinocchio merges them), and every body moves (the root one on the floating base). Always: each link's
rotational inertia is physical (positive semi-definite, each principal moment at most the sum of the
other two), and the mass matrix's diagonal at ``q = 0`` is positive: the whole robot's inertia about
its centre of mass is positive definite and what each revolute joint moves has inertia about its axis.
Unless ``allow_massless``: every body has mass > 0 (a massless link fixed to a massive one is fine;
bodies without mass are skipped by the diagonal checks when it is given). Point masses (mass, zero
inertia) are physical and accepted: laikago's URDFs are made of them.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.common.linalg import rot_rpy_np

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
#: Tolerance of the inertia checks, relative to the scale of the principal moments: a thin plate meets
#: the triangle inequality with equality and must pass despite rounding.
REL_TOL = 1e-9


class URDFError(ValueError):
    """A URDF that cannot be turned into a kinematic tree, with the element at fault."""


@dataclass(frozen=True)
class Inertial:
    mass: float
    com: np.ndarray  # (3,) in the link frame
    inertia: np.ndarray  # (3, 3) about the CoM, in the link frame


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

    @property
    def moves(self) -> bool:
        return self.kind != "fixed"


@dataclass(frozen=True)
class Tree:
    """Links in depth-first order from the root; ``joints[k]`` carries ``links[k + 1]``."""

    name: str
    root: str
    links: tuple[str, ...]
    inertials: dict[str, Inertial]
    joints: tuple[Joint, ...]
    children: dict[str, tuple[Joint, ...]] = field(default_factory=dict)

    @property
    def moving(self) -> tuple[Joint, ...]:
        """The joints with a degree of freedom, in tree order (the order of ``q``'s joint part)."""
        return tuple(j for j in self.joints if j.moves)


def _floats(text: str | None, n: int, what: str, default: tuple[float, ...] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise URDFError(f"{what}: missing")
        return np.array(default, dtype=float)
    parts = text.split()
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise URDFError(f"{what}: '{text}' is not {n} numbers") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise URDFError(f"{what}: '{text}' is not {n} finite numbers")
    return np.array(vals)


def _inertial(link: ET.Element, name: str) -> Inertial:
    el = link.find("inertial")
    if el is None:
        return Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    where = f"link '{name}' inertial"
    origin = el.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"{where} origin xyz", (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"{where} origin rpy", (0.0, 0.0, 0.0))
    mass_el = el.find("mass")
    mass = float(_floats(mass_el.get("value") if mass_el is not None else None, 1, f"{where} mass")[0])
    if mass < 0:
        raise URDFError(f"{where} mass: {mass} is negative")
    i_el = el.find("inertia")
    if i_el is None:
        raise URDFError(f"{where}: no <inertia>")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = {k: float(_floats(i_el.get(k), 1, f"{where} inertia {k}")[0]) for k in keys}
    inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    rot = rot_rpy_np(rpy)
    return Inertial(mass, xyz, rot @ inertia @ rot.T)


def _limit(limit: ET.Element | None, key: str, where: str) -> float | None:
    if limit is None or not limit.get(key):
        return None
    return float(_floats(limit.get(key), 1, f"{where} limit {key}")[0])


def parse(source: str | Path, *, allow_massless: bool = False) -> Tree:
    """Parse a URDF file (a path) or URDF text; ``allow_massless`` accepts bodies without mass."""
    text = Path(source).read_text() if isinstance(source, Path) else source
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"not well-formed XML: {exc}") from None
    if robot.tag != "robot":
        raise URDFError(f"the root element is <{robot.tag}>, not <robot>")
    links: dict[str, Inertial] = {}
    with_inertial: set[str] = set()
    for link in robot.findall("link"):
        name = link.get("name")
        if not name:
            raise URDFError("a <link> has no name")
        if name in links:
            raise URDFError(f"link '{name}' is defined twice")
        links[name] = _inertial(link, name)
        if link.find("inertial") is not None:
            with_inertial.add(name)
    joints: list[Joint] = []
    seen_child: dict[str, str] = {}
    names: set[str] = set()
    for el in robot.findall("joint"):
        name = el.get("name") or "?"
        kind = el.get("type")
        where = f"joint '{name}'"
        if name in names:
            raise URDFError(f"{where} is defined twice (joint names must be unique)")
        names.add(name)
        _refuse_mimic(el, where)
        if kind not in JOINT_TYPES:
            raise URDFError(f"{where}: type '{kind}' is not one of {', '.join(JOINT_TYPES)}")
        parent_el, child_el = el.find("parent"), el.find("child")
        parent = parent_el.get("link") if parent_el is not None else None
        child = child_el.get("link") if child_el is not None else None
        if parent not in links:
            raise URDFError(f"{where}: parent link '{parent}' does not exist")
        if child not in links:
            raise URDFError(f"{where}: child link '{child}' does not exist")
        if child in seen_child:
            raise URDFError(f"{where}: link '{child}' already has a parent joint '{seen_child[child]}'")
        seen_child[child] = name
        origin = el.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"{where} origin xyz", (0.0, 0.0, 0.0))
        rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"{where} origin rpy", (0.0, 0.0, 0.0))
        axis_el = el.find("axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, f"{where} axis", (1.0, 0.0, 0.0))
        if kind != "fixed":
            norm = float(np.linalg.norm(axis))
            if norm < 1e-12:
                raise URDFError(f"{where} axis: zero vector")
            axis = axis / norm
        limit = el.find("limit")
        effort = _limit(limit, "effort", where)
        if kind in ("revolute", "prismatic"):
            lower, upper = _limit(limit, "lower", where), _limit(limit, "upper", where)
        else:
            lower, upper = None, None
        if lower is not None and upper is not None and lower > upper:
            raise URDFError(f"{where} limit: lower {lower} above upper {upper}")
        joints.append(Joint(name, kind, parent, child, xyz, rpy, axis, effort, lower, upper))  # type: ignore[arg-type]
    roots = [n for n in links if n not in seen_child]
    if len(roots) != 1:
        raise URDFError(
            f"the tree needs exactly one root link (one without a parent joint), found {roots or 'none (a cycle)'}"
        )
    by_parent: dict[str, list[Joint]] = {n: [] for n in links}
    for j in joints:
        by_parent[j.parent].append(j)
    order: list[str] = []
    ordered: list[Joint] = []
    stack: list[tuple[str, Joint | None]] = [(roots[0], None)]
    visited: set[str] = set()
    while stack:
        node, via = stack.pop()
        if node in visited:
            raise URDFError(f"link '{node}' is reached twice: the joints form a cycle")
        visited.add(node)
        order.append(node)
        if via is not None:
            ordered.append(via)
        for j in reversed(by_parent[node]):
            stack.append((j.child, j))
    if len(order) != len(links):
        missing = sorted(set(links) - set(order))
        raise URDFError(f"links {missing} are not connected to the root '{roots[0]}' (a cycle)")
    tree = Tree(
        robot.get("name") or "robot",
        roots[0],
        tuple(order),
        links,
        tuple(ordered),
        {n: tuple(js) for n, js in by_parent.items()},
    )
    _check_inertials(tree, with_inertial, allow_massless)
    return tree


def _refuse_mimic(el: ET.Element, where: str) -> None:
    """A mimic joint would silently become a free degree of freedom: refuse it."""
    mimic = el.find("mimic")
    if mimic is None:
        return
    rule = f"{mimic.get('multiplier', '1')} * q_{mimic.get('joint')} + {mimic.get('offset', '0')}"
    raise URDFError(
        f"{where} mimics joint '{mimic.get('joint')}' (q = {rule}): mimic joints are not supported; "
        "make it a fixed joint or an independent one"
    )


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


def _moments(inertia: np.ndarray) -> np.ndarray:
    """Eigenvalues of a symmetric rotational inertia, ascending."""
    return np.linalg.eigvalsh(0.5 * (inertia + inertia.T))


def _show(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in values) + "]"


def _check_inertials(tree: Tree, with_inertial: set[str], allow_massless: bool = False) -> None:
    """Refuse inertials that no rigid body has or that make the mass matrix singular (see the module doc)."""
    for link in tree.links:
        check_link_inertia(link, tree.inertials[link])
    parent_joint = {j.child: j for j in tree.joints}
    massive: set[str] = set()
    for head, links in bodies(tree).items():
        if sum(tree.inertials[k].mass for k in links) > 0:
            massive.add(head)
        elif not allow_massless:
            _refuse_massless(head, links, parent_joint.get(head), with_inertial)
    _check_moved_inertia(tree, massive)


def check_link_inertia(link: str, ine: Inertial) -> None:
    """A physical rotational inertia: positive semi-definite, each principal moment at most the other two's sum."""
    moments = _moments(ine.inertia)
    slack = REL_TOL * float(np.abs(moments).sum())
    where = f"link '{link}' inertia"
    if moments[0] < -slack:
        raise URDFError(f"{where}: principal moments {_show(moments)}: not positive semi-definite (one is negative)")
    if moments[2] > moments[0] + moments[1] + slack:
        raise URDFError(
            f"{where}: principal moments {_show(moments)} break the triangle inequality "
            "(each must be at most the sum of the other two)"
        )


def _refuse_massless(head: str, links: list[str], mover: Joint | None, with_inertial: set[str]) -> None:
    """A moving body without mass: one line naming its link, what moves it and what is fixed to it."""
    moved = "the floating base" if mover is None else f"moved by joint '{mover.name}'"
    fixed = f"; fixed to it: {', '.join(links[1:])}" if len(links) > 1 else ""
    what = "no <inertial>" if not with_inertial.intersection(links) else "mass 0"
    raise URDFError(
        f"link '{head}' ({moved}{fixed}): {what}, but a moving body needs mass > 0 "
        "(its mass matrix is singular); --allow-massless (allow_massless = true in frames.toml) accepts it"
    )


def _zero_poses(tree: Tree) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Rotation and origin of every link frame in the root's, every joint at 0."""
    out = {tree.root: (np.eye(3), np.zeros(3))}
    for j in tree.joints:
        r_par, p_par = out[j.parent]
        out[j.child] = (r_par @ rot_rpy_np(j.rpy), p_par + r_par @ j.xyz)
    return out


def placed(ine: Inertial, rot: np.ndarray, origin: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """A link's mass, first moment and inertia about a frame's origin, the link's frame at
    ``(rot, origin)`` in it."""
    c = origin + rot @ ine.com
    return ine.mass, ine.mass * c, rot @ ine.inertia @ rot.T + ine.mass * (c @ c * np.eye(3) - np.outer(c, c))


def _carried(
    tree: Tree, poses: dict[str, tuple[np.ndarray, np.ndarray]]
) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """Per link, for it and all it carries at ``q = 0``: mass, first moment and inertia about the root origin."""
    out: dict[str, tuple[float, np.ndarray, np.ndarray]] = {}
    for link in reversed(tree.links):
        m, h, i_o = placed(tree.inertials[link], *poses[link])
        for j in tree.children[link]:
            cm, ch, ci = out[j.child]
            m, h, i_o = m + cm, h + ch, i_o + ci
        out[link] = (m, h, i_o)
    return out


def _about(mass: float, first: np.ndarray, i_o: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Inertia about ``point`` from the one about the origin (parallel axes, without dividing by the mass)."""
    shift = (mass * point @ point - 2 * first @ point) * np.eye(3)
    return i_o + shift + np.outer(first, point) + np.outer(point, first) - mass * np.outer(point, point)


def _check_moved_inertia(tree: Tree, massive: set[str]) -> None:
    """The mass matrix's diagonal at ``q = 0``: the whole robot on the base, and about each revolute axis."""
    poses = _zero_poses(tree)
    carried = _carried(tree, poses)
    if tree.root in massive:
        _check_base_inertia(tree.root, *carried[tree.root])
    for j in tree.joints:
        if j.kind not in ("revolute", "continuous") or j.child not in massive:
            continue
        rot, pivot = poses[j.child]
        axis = rot @ j.axis
        i_p = _about(*carried[j.child], pivot)
        if axis @ i_p @ axis <= REL_TOL * float(np.trace(i_p)):
            raise URDFError(
                f"joint '{j.name}': link '{j.child}' and all it carries have no inertia about the joint axis "
                f"at q = 0 ({axis @ i_p @ axis:.3g} kg m^2; the mass matrix is singular)"
            )


def _check_base_inertia(root: str, mass: float, first: np.ndarray, i_o: np.ndarray) -> None:
    """The floating base moves the whole robot: its inertia about the centre of mass must be positive definite."""
    moments = _moments(_about(mass, first, i_o, first / mass))
    if moments[0] <= REL_TOL * float(np.abs(moments).sum()):
        raise URDFError(
            f"link '{root}' (the floating base, with all it carries at q = 0): principal moments "
            f"{_show(moments)} about the centre of mass: not positive definite (the mass matrix is singular)"
        )
