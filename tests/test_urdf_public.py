"""Every URDF others ship, imported as a user would: example-robot-data's robots and pybullet_data's.

Each file is parsed with no flag; where that is refused, with ``mend_inertia`` (and, for the listed
ones, ``allow_massless``). Pinocchio reads the same file: every file it loads must import with no flag
or with ``--mend-inertia`` (at most :data:`MAX_MENDED` of example-robot-data's), except those whose mass
matrix is singular, where Pinocchio's own mass matrix shows the singularity the refusal names. Files
Pinocchio refuses too are listed with our reason. Every file's outcome is written to
``out/checks/urdf_public.json``.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from bench import pinocchio as pb
from models.common.urdf import URDFError, parse
from tests.conftest import record

pin = pytest.importorskip("pinocchio")

MAX_MENDED = 5
#: Files whose mass matrix is singular as written (``--allow-massless`` imports them): a joint that
#: moves only massless links, or a free rod that cannot spin about its own axis.
SINGULAR = {
    "erd/romeo_description/urdf/romeo.urdf": "joint 'LHand'",
    "erd/romeo_description/urdf/romeo_laas_small.urdf": "moved by joint 'l_gripper_joint'",
    **{f"pybullet/random_urdfs/{k:03d}/{k:03d}.urdf": "principal moments [0, 1, 1]" for k in range(1000)},
}
#: Files Pinocchio 4.1 refuses too, with the start of our reason.
REFUSED_BY_BOTH = {
    "erd/ur_description/urdf/ur3.urdf": "",
    "pybullet/bicycle/bike.urdf": "is not 3 numbers",  # commas in an origin
    "pybullet/biped/biped2d_pybullet.urdf": "'-1.57.' is not a number",
    "pybullet/humanoid/humanoid.urdf": "not well-formed XML",
    "pybullet/husky/husky.urdf": "$(optenv HUSKY_IMU_XYZ",  # an unexpanded xacro expression
    "pybullet/quadruped/microtaur/microtaur.urdf": "has 4, not 3 numbers",
    "pybullet/spherical_joint_limit.urdf": "type 'spherical'",
    "pybullet/torus_deform.urdf": "found none (a cycle)",  # a deformable body: no link at all
}


def _files() -> dict[str, Path]:
    out = {
        f"pybullet/{p.relative_to(pybullet_data.getDataPath()).as_posix()}": p
        for p in _urdfs(pybullet_data.getDataPath())
    }
    for prefix in pb.prefixes():
        robots = prefix / "share" / "example-robot-data" / "robots"
        if robots.is_dir():
            out.update({f"erd/{p.relative_to(robots).as_posix()}": p for p in _urdfs(robots)})
            break
    return out


def _urdfs(root: str | Path) -> list[Path]:
    return sorted(Path(root).rglob("*.urdf"))


@contextlib.contextmanager
def _quiet():
    """Pinocchio's parser prints to the C++ streams: silence file descriptors 1 and 2."""
    saved = [os.dup(1), os.dup(2)]
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            for fd, old in zip((1, 2), saved, strict=True):
                os.dup2(old, fd)
                os.close(old)


def _pinocchio(path: Path, floating: bool):
    try:
        with _quiet():
            return pin.buildModelFromUrdf(str(path), *((pin.JointModelFreeFlyer(),) if floating else ()))
    except (RuntimeError, ValueError, TypeError):
        return None


def _outcome(path: Path) -> tuple[str, str, str]:
    """``(outcome, base, detail)``: ``imports`` (why the base), ``mend`` (the changes), ``singular`` (the
    refusal; ``--allow-massless`` imports it) or ``refused`` (why; base ``""``)."""
    try:
        tree = parse(path)
        return "imports", tree.base, f"{tree.base_why}; {len(tree.notes)} notes"
    except URDFError as exc:
        first = str(exc)
    try:
        tree = parse(path, mend_inertia=True)
        return "mend", tree.base, "; ".join(m.line() for m in tree.mends)
    except URDFError as exc:
        first = str(exc)  # what remains once mended
    try:
        return "singular", parse(path, mend_inertia=True, allow_massless=True).base, first
    except URDFError:
        return "refused", "", first


def _singular_in_pinocchio(model) -> float:
    """The smallest eigenvalue of Pinocchio's mass matrix scaled to a unit diagonal, at a random q."""
    data = model.createData()
    m = pin.crba(model, data, pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)))
    m = np.triu(m) + np.triu(m, 1).T
    d = np.diag(m)
    if np.any(d <= 1e-12 * max(d.max(), 1e-300)):
        return 0.0
    return float(np.linalg.eigvalsh(m / np.sqrt(np.outer(d, d)))[0])


def test_every_public_urdf_imports_as_pinocchio_loads_it():
    files = _files()
    if not any(k.startswith("erd/") for k in files):
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    listing: dict[str, dict[str, str]] = {}
    wrong: list[str] = []
    for key, path in files.items():
        outcome, base, detail = _outcome(path)
        model = _pinocchio(path, base == "floating")
        listing[key] = {
            "outcome": outcome,
            "base": base,
            "detail": detail,
            "pinocchio": "loads" if model else "refuses",
        }
        if key in REFUSED_BY_BOTH:
            if outcome != "refused" or model is not None or REFUSED_BY_BOTH[key] not in detail:
                wrong.append(f"{key}: expected refused by both ({REFUSED_BY_BOTH[key]!r}), got {listing[key]}")
        elif key in SINGULAR:
            if outcome != "singular" or SINGULAR[key] not in detail:
                wrong.append(f"{key}: expected singular ({SINGULAR[key]!r}), got {listing[key]}")
            elif model is not None and _singular_in_pinocchio(model) > 1e-9:
                wrong.append(f"{key}: refused as singular but Pinocchio's mass matrix is regular")
        elif model is None or outcome not in ("imports", "mend"):
            wrong.append(f"{key}: {listing[key]}")
    record("urdf_public", listing)
    assert not wrong, "\n".join(wrong)
    mended = sorted(k for k, v in listing.items() if k.startswith("erd/") and v["outcome"] == "mend")
    assert len(mended) <= MAX_MENDED, mended
    counts = {o: sum(v["outcome"] == o for v in listing.values()) for o in ("imports", "mend", "singular", "refused")}
    print(f"{len(listing)} URDFs: {counts}; mended in example-robot-data: {mended}")
