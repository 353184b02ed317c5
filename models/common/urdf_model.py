"""A model made from a URDF alone: ``models/<name>/model.urdf`` (and optionally ``frames.toml``).

Functions, in the conventions of :mod:`models.common.rbd`: ``mass_matrix(q)``, ``bias_forces(q, v)``,
``com(q)``, and for the named frames (``frames.toml``: ``frames = ["link", ...]``; by default every
leaf link) ``frame_pose(q)`` (positions, one row per frame, and rotations, one row-major 3x3 per
row), ``frame_jacobian(q)`` (6 rows per frame: linear over angular, world-aligned) and
``frame_jdot_v(q, v)``. ``roughgen generate --urdf PATH --name NAME`` creates such a folder.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import casadi as ca
import numpy as np

from models.common.rbd import FloatingBase
from models.common.spec import Inputs, ModelDef, Sampler
from models.common.urdf import Tree, URDFError, parse

URDF_FILE = "model.urdf"
FRAMES_FILE = "frames.toml"


def leaf_links(tree: Tree) -> list[str]:
    return [link for link in tree.links if not tree.children[link]]


def read_frames(folder: Path, tree: Tree) -> list[str]:
    path = folder / FRAMES_FILE
    if not path.is_file():
        return leaf_links(tree)
    try:
        frames = tomllib.loads(path.read_text()).get("frames")
    except tomllib.TOMLDecodeError as exc:
        raise URDFError(f"{FRAMES_FILE}: {exc}") from None
    if not isinstance(frames, list) or not frames or not all(isinstance(f, str) for f in frames):
        raise URDFError(f"{FRAMES_FILE}: 'frames' must be a non-empty list of link names")
    unknown = [f for f in frames if f not in tree.inertials]
    if unknown:
        raise URDFError(f"{FRAMES_FILE}: no link named {', '.join(unknown)}")
    return frames


def build(name: str, tree: Tree, frames: list[str]) -> ModelDef:
    fb = FloatingBase(tree)
    q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", fb.nv)
    poses = [fb.frame_pose(q, f) for f in frames]
    positions = ca.vertcat(*(p.T for p, _ in poses))
    rotations = ca.vertcat(*(ca.reshape(r.T, 1, 9) for _, r in poses))  # row-major per frame
    jacobian = ca.vertcat(*(fb.frame_jacobian(q, f) for f in frames))
    jdot_v = ca.vertcat(*(fb.frame_motion(q, v, f)[1] for f in frames))
    functions = [
        ca.Function("mass_matrix", [q], [fb.mass_matrix(q)], ["q"], ["M"]),
        ca.Function("bias_forces", [q, v], [fb.bias_forces(q, v)], ["q", "v"], ["b"]),
        ca.Function("com", [q], [fb.com(q)], ["q"], ["com"]),
        ca.Function("frame_pose", [q], [positions, rotations], ["q"], ["p", "R"]),
        ca.Function("frame_jacobian", [q], [jacobian], ["q"], ["J"]),
        ca.Function("frame_jdot_v", [q, v], [jdot_v], ["q", "v"], ["Jdot_v"]),
    ]
    samplers = {f.name(): _sampler(fb, f.name_in()) for f in functions}
    return ModelDef(
        name=name,
        functions=functions,
        controllers=[],
        doc=f"floating-base dynamics of the URDF robot '{tree.name}' ({fb.nj} joints; frames: {', '.join(frames)})",
        samplers=samplers,
    )


def _sampler(fb: FloatingBase, names: list[str]) -> Sampler:
    """A unit quaternion, joint angles over a turn, standard normal velocities: only the inputs in ``names``."""

    def sample(rng: np.random.Generator) -> Inputs:
        quat = rng.normal(size=4)
        q = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, fb.nj)])
        both: Inputs = {"q": q, "v": rng.normal(size=fb.nv)}
        return {k: both[k] for k in names}

    return sample


def load(folder: Path) -> ModelDef:
    tree = parse(folder / URDF_FILE)
    return build(folder.name, tree, read_frames(folder, tree))
