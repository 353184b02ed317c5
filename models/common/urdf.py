"""URDF text to a checked kinematic tree (:class:`models.common.urdf_tree.Tree`).

Meshes, visuals, collisions and velocity limits are ignored. Problems (malformed XML, a missing parent
or child, a cycle, two roots, an unknown joint type, two joints with one name, a mimic rule naming no
moving joint, a bad number) raise one :class:`URDFError` that names the element.

The base is ``fixed`` or ``floating`` as asked; when not asked, a root link named ``world`` or a root
body without mass (the root link and every link fixed to it) is bolted to the world, and anything else
floats. A ``<mimic>`` joint keeps its place in the tree but leaves ``q`` and ``v``: it follows the
joint it names (through any chain of mimics) by ``multiplier * q + offset``, as Pinocchio models it.
The inertials are then checked on the rigid bodies that move (:mod:`models.common.inertia`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np

from models.common.inertia import check as check_inertia
from models.common.linalg import rot_rpy_np
from models.common.urdf_tree import BASES, Inertial, Joint, Mimic, Tree, URDFError, bodies

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


def _floats(text: str | None, n: int, what: str, default: tuple[float, ...] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise URDFError(f"{what}: missing")
        return np.array(default, dtype=float)
    parts = text.split()
    count = "a number" if n == 1 else f"{n} numbers"
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise URDFError(f"{what}: '{text}' is not {count}") from None
    if len(vals) != n:
        raise URDFError(f"{what}: '{text}' has {len(vals)}, not {count}")
    if not all(math.isfinite(v) for v in vals):
        raise URDFError(f"{what}: '{text}' is not {count.replace('number', 'finite number')}")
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


def parse(
    source: str | Path,
    *,
    allow_massless: bool = False,
    base: str | None = None,
    mend_inertia: bool = False,
) -> Tree:
    """Parse and check a URDF file (a path) or URDF text.

    ``base`` is ``"fixed"``, ``"floating"`` or ``None`` (chosen from the root); ``allow_massless`` accepts
    a singular mass matrix; ``mend_inertia`` mends unphysical bodies instead of refusing them.
    """
    if base is not None and base not in BASES:
        raise URDFError(f"base '{base}' is not one of {', '.join(BASES)}")
    text = Path(source).read_text() if isinstance(source, Path) else source
    try:
        robot = ET.fromstring(text.lstrip())  # blank lines before the XML declaration, as urdfdom allows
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
    notes: list[str] = []
    seen_child: dict[str, str] = {}
    names: set[str] = set()
    for el in robot.findall("joint"):
        name = el.get("name") or "?"
        kind = el.get("type")
        where = f"joint '{name}'"
        if name in names:
            raise URDFError(f"{where} is defined twice (joint names must be unique)")
        names.add(name)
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
            notes.append(f"{where} limit: lower {lower} above upper {upper}: its position limits are ignored")
            lower, upper = None, None
        mimic = _mimic(el.find("mimic"), where)
        if mimic is not None and kind == "fixed":
            notes.append(f"{where} is fixed: its mimic rule (joint '{mimic.joint}') is ignored")
            mimic = None
        joints.append(Joint(name, kind, parent, child, xyz, rpy, axis, effort, lower, upper, mimic))  # type: ignore[arg-type]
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
    ordered = _resolve_mimics(ordered, notes)
    children = {n: tuple(j for j in ordered if j.parent == n) for n in links}
    name = robot.get("name") or "robot"
    tree = Tree(name, roots[0], tuple(order), links, tuple(ordered), children)
    chosen, why = choose_base(tree, base)
    tree = Tree(name, roots[0], tuple(order), links, tuple(ordered), children, chosen, why, tuple(notes))
    return check_inertia(tree, with_inertial, allow_massless=allow_massless, mend=mend_inertia)


def choose_base(tree: Tree, base: str | None) -> tuple[str, str]:
    """The base asked for, or the root's: ``world`` or a massless root body is fixed; and why."""
    if base is not None:
        return base, "given"
    if tree.root == "world":
        return "fixed", "the root link is 'world'"
    root_body = bodies(tree)[tree.root]
    if sum(tree.inertials[k].mass for k in root_body) <= 0:
        return "fixed", f"the root link '{tree.root}' and the links fixed to it have no mass"
    return "floating", f"the root link '{tree.root}' has mass"


def _mimic(el: ET.Element | None, where: str) -> Mimic | None:
    if el is None:
        return None
    target = el.get("joint")
    if not target:
        raise URDFError(f"{where} mimic: no joint named")
    multiplier = float(_floats(el.get("multiplier"), 1, f"{where} mimic multiplier", (1.0,))[0])
    offset = float(_floats(el.get("offset"), 1, f"{where} mimic offset", (0.0,))[0])
    if multiplier == 0:
        raise URDFError(f"{where} mimic multiplier: 0 (the joint would be fixed: make it a fixed joint)")
    return Mimic(target, multiplier, offset)


def _resolve_mimics(joints: list[Joint], notes: list[str]) -> list[Joint]:
    """Each mimic rule rewritten to name an independent moving joint (a chain of mimics composed); a rule
    naming no joint of the file leaves the joint independent, with a note (as Pinocchio without mimics)."""
    by_name = {j.name: j for j in joints}
    out = []
    for j in joints:
        if j.mimic is not None and j.mimic.joint not in by_name:
            notes.append(f"joint '{j.name}' mimics joint '{j.mimic.joint}', which does not exist: kept independent")
            j = replace(j, mimic=None)
            by_name[j.name] = j
        if j.mimic is None:
            out.append(j)
            continue
        multiplier, offset, at, seen = 1.0, 0.0, j, [j.name]
        while at.mimic is not None:
            rule = at.mimic
            target = by_name.get(rule.joint)
            if target is None or not target.moves:
                what = "does not exist" if target is None else "is fixed"
                raise URDFError(f"joint '{at.name}' mimics joint '{rule.joint}', which {what}")
            if target.name in seen:
                raise URDFError(f"joint '{j.name}': its mimic rules form a cycle ({' -> '.join([*seen, target.name])})")
            multiplier, offset = multiplier * rule.multiplier, multiplier * rule.offset + offset
            at = target
            seen.append(at.name)
        out.append(replace(j, mimic=Mimic(at.name, multiplier, offset)))
    return out
