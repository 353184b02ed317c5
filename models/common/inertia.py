"""The physics checks of a URDF tree: inertia on the rigid bodies that move, and a regular mass matrix.

A *body* is a link with every link fixed to it (as the dynamics merge them). Each body that moves
(every body but the root on a fixed base) must have a physical inertia about its centre of mass:
positive semi-definite, each principal moment at most the sum of the other two, within a rounding
tolerance of :data:`BODY_TOL` times the body's inertia about its joint (the trace), so that the zeros
a CAD export writes as ``-2e-22`` pass. A link's own inertia that breaks these rules is only a note when
the body it belongs to is physical (a sensor of a few grams fixed to a trunk); ``mend`` moves an
unphysical body's principal moments to the nearest physical ones instead of refusing it.

The mass matrix at a generic configuration must be regular: every moving subtree has mass, every revolute joint moves
inertia about its axis, the whole robot on a floating base has a positive-definite inertia, and the
matrix itself (mimic joints folded into the joints they follow) is positive definite, which accepts a
massless link between the joints of a hip or a wrist and refuses one between two coaxial joints.
``allow_massless`` skips these regularity checks where the robot's mass makes them fail.
"""

from __future__ import annotations

import numpy as np

from models.common.urdf_tree import Inertial, Joint, Mend, Tree, URDFError, bodies, link_poses, placed, zero_poses

#: A link's own check, relative to the scale of its principal moments: a thin plate meets the triangle
#: inequality with equality and must pass despite rounding.
REL_TOL = 1e-9
#: A body's check, relative to the trace of its inertia about its joint: the digits rounded away.
BODY_TOL = 1e-6
MEND_HINT = "--mend-inertia (mend_inertia = true in frames.toml) moves them to the nearest physical ones"
SINGULAR_HINT = "--allow-massless (allow_massless = true in frames.toml) accepts it"


def moments(inertia: np.ndarray) -> np.ndarray:
    """Eigenvalues of a symmetric rotational inertia, ascending."""
    return np.linalg.eigvalsh(0.5 * (inertia + inertia.T))


def show(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in values) + "]"


def finding(lam: np.ndarray, slack: float) -> str | None:
    """What is unphysical about the principal moments ``lam`` (ascending) beyond ``slack``, or None."""
    if lam[0] < -slack:
        return f"not positive semi-definite (one is negative: {lam[0]:.3g})"
    excess = lam[2] - lam[0] - lam[1]
    if excess > slack:
        by = f"by {100 * excess / (lam[0] + lam[1]):.3g} %" if lam[0] + lam[1] > 0 else f"by {excess:.3g} kg m^2"
        return f"break the triangle inequality {by} (each must be at most the sum of the other two)"
    return None


def check_link_inertia(link: str, ine: Inertial) -> None:
    """A physical rotational inertia for one link on its own; raises :class:`URDFError` naming it."""
    lam = moments(ine.inertia)
    bad = finding(lam, REL_TOL * float(np.abs(lam).sum()))
    if bad:
        raise URDFError(f"link '{link}' inertia: principal moments {show(lam)} {bad}")


def nearest_physical(lam: np.ndarray) -> np.ndarray:
    """Principal moments (ascending) moved to physical ones: negatives to zero, then the largest's excess
    over the other two's sum split evenly (the Euclidean projection onto the triangle inequality)."""
    out = np.maximum(lam, 0.0)
    excess = out[2] - out[0] - out[1]
    if excess > 0:
        out = out + excess / 3 * np.array([1.0, 1.0, -1.0])
    return out


def check(tree: Tree, with_inertial: set[str], *, allow_massless: bool = False, mend: bool = False) -> Tree:
    """``tree`` checked (see the module doc), with its notes and, with ``mend``, its mended inertias."""
    inertials = dict(tree.inertials)
    notes: list[str] = []
    mends: list[Mend] = []
    parent_joint = {j.child: j for j in tree.joints}
    poses = zero_poses(tree)
    for head, links in bodies(tree).items():
        moves = head != tree.root or tree.floating
        _check_body(tree, head, links, parent_joint.get(head), poses, inertials, moves, mend, notes, mends)
    checked = Tree(
        tree.name,
        tree.root,
        tree.links,
        inertials,
        tree.joints,
        tree.children,
        tree.base,
        tree.base_why,
        (*tree.notes, *notes),
        tuple(mends),
    )
    if not allow_massless:
        check_regular(checked, with_inertial)
    return checked


def _where(head: str, links: list[str], mover: Joint | None) -> str:
    moved = "the floating base" if mover is None else f"moved by joint '{mover.name}'"
    fixed = f"; fixed to it: {', '.join(links[1:])}" if len(links) > 1 else ""
    return f"link '{head}' ({moved}{fixed})"


def _check_body(
    tree: Tree,
    head: str,
    links: list[str],
    mover: Joint | None,
    poses: dict[str, tuple[np.ndarray, np.ndarray]],
    inertials: dict[str, Inertial],
    moves: bool,
    mend: bool,
    notes: list[str],
    mends: list[Mend],
) -> None:
    """One body: its links' own findings as notes, its inertia about its CoM checked (or mended)."""
    r_h, p_h = poses[head]
    local = {k: (r_h.T @ poses[k][0], r_h.T @ (poses[k][1] - p_h)) for k in links}
    parts = [placed(inertials[k], *local[k]) for k in links]
    mass = sum(x[0] for x in parts)
    first = sum((x[1] for x in parts), np.zeros(3))
    i_o = sum((x[2] for x in parts), np.zeros((3, 3)))
    bad = None
    if moves and mass > 0:
        c = first / mass
        i_c = i_o - mass * (c @ c * np.eye(3) - np.outer(c, c))
        lam, vec = np.linalg.eigh(0.5 * (i_c + i_c.T))
        slack = BODY_TOL * float(np.trace(i_o))
        bad = finding(lam, slack)
    if not bad:  # the links' own findings are harmless: say so
        for k in links:
            lam_k = moments(inertials[k].inertia)
            own = finding(lam_k, REL_TOL * float(np.abs(lam_k).sum()))
            if own and (len(links) > 1 or not moves):
                why = "does not move (the fixed base)" if not moves else f"of link '{head}', which is physical"
                notes.append(f"link '{k}' inertia: principal moments {show(lam_k)} {own}; harmless: the body {why}")
        return
    if not mend:
        raise URDFError(
            f"{_where(head, links, mover)}: principal moments {show(lam)} kg m^2 about its centre of mass {bad}; "
            f"tolerance {slack:.3g} kg m^2 ({BODY_TOL:g} of the trace of its inertia about its "
            f"{'joint' if mover else 'origin'}); {MEND_HINT}"
        )
    after = nearest_physical(lam)
    target = max(links, key=lambda k: inertials[k].mass)  # the link that carries the body's inertia
    change = local[target][0].T @ (vec @ np.diag(after - lam) @ vec.T) @ local[target][0]
    old = inertials[target]
    inertials[target] = Inertial(old.mass, old.com, old.inertia + 0.5 * (change + change.T))
    mends.append(Mend(head, target, lam, after))


def _refuse_massless(head: str, links: list[str], mover: Joint | None, with_inertial: set[str]) -> None:
    """A moving subtree without mass: one line naming its link, what moves it and what is fixed to it."""
    what = "no <inertial>" if not with_inertial.intersection(links) else "mass 0"
    raise URDFError(
        f"{_where(head, links, mover)}: {what}, and nothing it carries has mass: the mass matrix is singular; "
        + SINGULAR_HINT
    )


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


def _spatial(mass: float, first: np.ndarray, i_o: np.ndarray) -> np.ndarray:
    """The 6 x 6 spatial inertia about the origin, rows and columns in (angular, linear) order."""
    hx = np.array([[0, -first[2], first[1]], [first[2], 0, -first[0]], [-first[1], first[0], 0]])
    return np.block([[i_o, hx], [hx.T, mass * np.eye(3)]])


def check_regular(tree: Tree, with_inertial: set[str]) -> None:
    """Refuse a tree whose mass matrix is singular at a generic configuration (seeded joint values in
    [-1, 1], away from the gimbal poses ``q = 0`` often is), naming what makes it so."""
    rng = np.random.default_rng(0)
    values = {
        j.name: float(x) for j, x in zip(tree.independent, rng.uniform(-1, 1, len(tree.independent)), strict=True)
    }
    poses = link_poses(tree, values)
    carried = _carried(tree, poses)
    if tree.floating:
        if carried[tree.root][0] <= 0:
            _refuse_massless(tree.root, bodies(tree)[tree.root], None, with_inertial)
        _check_base_inertia(tree.root, *carried[tree.root])
    m = _folded_mass_matrix(tree, poses, carried)
    nb = 6 if tree.floating else 0
    groups = bodies(tree)
    for c, j in enumerate(tree.independent):
        driven = [x for x in tree.moving if x.name == j.name or (x.mimic and x.mimic.joint == j.name)]
        if all(carried[x.child][0] <= 0 for x in driven):
            _refuse_massless(j.child, groups[j.child], j, with_inertial)
        if j.kind != "prismatic":
            scale = sum(float(np.trace(_about(*carried[x.child], poses[x.child][1]))) for x in driven)
            if m[nb + c, nb + c] <= REL_TOL * scale:
                raise URDFError(
                    f"joint '{j.name}': link '{j.child}' and all it carries have no inertia about the joint axis "
                    f"({m[nb + c, nb + c]:.3g} kg m^2): the mass matrix is singular; {SINGULAR_HINT}"
                )
    if not len(m):
        return
    d = 1 / np.sqrt(np.diag(m))
    lam, vec = np.linalg.eigh(d[:, None] * m * d[None, :])  # unit diagonal: kilograms and kg m^2 alike
    if lam[0] > REL_TOL:
        return
    names = ["the base"] * nb + [j.name for j in tree.independent]
    weight = np.abs(vec[:, 0])
    involved = [names[i] for i in np.flatnonzero(weight > 0.1 * weight.max())]
    raise URDFError(
        f"the mass matrix is singular (scaled to a unit diagonal, its smallest eigenvalue is {lam[0]:.3g}): a "
        f"motion of {', '.join(dict.fromkeys(involved))} moves no inertia (a massless link between coaxial "
        f"joints?); {SINGULAR_HINT}"
    )


def _check_base_inertia(root: str, mass: float, first: np.ndarray, i_o: np.ndarray) -> None:
    """The floating base moves the whole robot: its inertia about the centre of mass must be positive definite."""
    lam = moments(_about(mass, first, i_o, first / mass))
    if lam[0] <= REL_TOL * float(np.abs(lam).sum()):
        raise URDFError(
            f"link '{root}' (the floating base, with all it carries): principal moments "
            f"{show(lam)} about the centre of mass: not positive definite: the mass matrix is singular; {SINGULAR_HINT}"
        )


def _folded_mass_matrix(
    tree: Tree,
    poses: dict[str, tuple[np.ndarray, np.ndarray]],
    carried: dict[str, tuple[float, np.ndarray, np.ndarray]],
) -> np.ndarray:
    """The mass matrix from the composite inertias in the root frame, mimic joints folded into the joints
    they follow (``G^T M G``)."""
    parent_joint = {j.child: j for j in tree.joints}
    above: dict[str, set[str]] = {}  # the moving joints above each link, its own included
    for link in tree.links:
        j = parent_joint.get(link)
        above[link] = set() if j is None else above[j.parent] | ({j.name} if j.moves else set())
    moving = list(tree.moving)
    subspace = {}
    for j in moving:
        rot, pivot = poses[j.child]
        axis = rot @ j.axis
        subspace[j.name] = (
            np.concatenate([np.zeros(3), axis])
            if j.kind == "prismatic"
            else np.concatenate([axis, np.cross(pivot, axis)])
        )
    cols = {j.name: i for i, j in enumerate(tree.independent)}
    nb = 6 if tree.floating else 0
    fold = np.zeros((nb + len(moving), nb + len(cols)))  # full coordinates = fold @ independent ones
    fold[:nb, :nb] = np.eye(nb)
    for i, j in enumerate(moving):
        fold[nb + i, nb + cols[j.mimic.joint if j.mimic else j.name]] = j.mimic.multiplier if j.mimic else 1.0
    full = np.zeros((nb + len(moving),) * 2)
    if tree.floating:
        full[:6, :6] = _spatial(*carried[tree.root])
    for a, ja in enumerate(moving):
        if tree.floating:
            full[:6, nb + a] = full[nb + a, :6] = _spatial(*carried[ja.child]) @ subspace[ja.name]
        for b, jb in enumerate(moving):
            if ja.name in above[jb.child]:  # jb at or below ja: jb's subtree's inertia
                full[nb + a, nb + b] = full[nb + b, nb + a] = (
                    subspace[ja.name] @ _spatial(*carried[jb.child]) @ subspace[jb.name]
                )
    return fold.T @ full @ fold
