"""A URDF tree for symbolic dynamics: links with inertials, joints with their placements and axes.

Meshes, visuals, collisions and velocity limits are ignored. Problems (malformed XML, a
missing parent or child, a cycle, two roots, an unknown joint type, a bad number) raise one
:class:`URDFError` that names the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from models.common.linalg import rot_rpy

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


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
    rot = np.array(ca.DM(rot_rpy(ca.DM(rpy))))
    return Inertial(mass, xyz, rot @ inertia @ rot.T)


def _limit(limit: ET.Element | None, key: str, where: str) -> float | None:
    if limit is None or not limit.get(key):
        return None
    return float(_floats(limit.get(key), 1, f"{where} limit {key}")[0])


def parse(source: str | Path) -> Tree:
    """Parse a URDF file (a path) or URDF text."""
    text = Path(source).read_text() if isinstance(source, Path) else source
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"not well-formed XML: {exc}") from None
    if robot.tag != "robot":
        raise URDFError(f"the root element is <{robot.tag}>, not <robot>")
    links: dict[str, Inertial] = {}
    for link in robot.findall("link"):
        name = link.get("name")
        if not name:
            raise URDFError("a <link> has no name")
        if name in links:
            raise URDFError(f"link '{name}' is defined twice")
        links[name] = _inertial(link, name)
    joints: list[Joint] = []
    seen_child: dict[str, str] = {}
    for el in robot.findall("joint"):
        name = el.get("name") or "?"
        kind = el.get("type")
        where = f"joint '{name}'"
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
    return Tree(
        robot.get("name") or "robot",
        roots[0],
        tuple(order),
        links,
        tuple(ordered),
        {n: tuple(js) for n, js in by_parent.items()},
    )
