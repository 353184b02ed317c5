"""A model made from a URDF alone: ``models/<name>/model.urdf`` (and optionally ``frames.toml``).

Functions, in the conventions of :mod:`models.common.rbd`: ``mass_matrix(q)``, ``bias_forces(q, v)``,
``com(q)``, and for the named frames (``frames.toml``: ``frames = ["link", ...]``; by default every
leaf link) ``frame_pose(q)`` (positions, one row per frame, and rotations, one row-major 3x3 per
row), ``frame_jacobian(q)`` (6 rows per frame: linear over angular, world-aligned) and
``frame_jdot_v(q, v)``. On request (``frames.toml``: ``functions = [...]``, which replaces the list
above) also ``inverse_dynamics(q, v, a)`` (``tau``, recursive Newton-Euler), ``forward_dynamics(q, v,
tau)`` (``a``, articulated-body algorithm) and ``rnea_derivatives(q, v, a)``
(``dtau_dq``, ``dtau_dv``: the derivatives of ``tau``, ``dq`` in the tangent space as Pinocchio's
``computeRNEADerivatives``) and ``whole_body_terms(q, v)`` (``M``, ``b``, ``J``, ``Jdot_v``, ``com`` in one
function, sharing their kinematics). ``roughgen generate --urdf PATH --name NAME`` creates such a folder.

``frames.toml`` may also set ``base = "fixed"`` or ``"floating"`` (by default read off the root link:
see :func:`models.common.urdf.choose_base`), ``mend_inertia = true`` (bodies whose inertia is unphysical
beyond rounding moved to the nearest physical one, each change listed by ``generate``) and
``allow_massless = true`` (bodies without mass accepted, the mass matrix then possibly singular; by
default :func:`models.common.urdf.parse` refuses them). The model's ``coordinates`` name each entry of
``q`` and ``v``: on a floating base the base (``base_x`` .. ``base_qw``, ``base_vx`` .. ``base_wz``), then
the joints in tree order (depth first from the root, children in file order; a mimic joint has none).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from models.common.rbd import TreeDynamics
from models.common.spec import Inputs, ModelDef, Sampler, TargetTick
from models.common.urdf import URDFError, parse
from models.common.urdf_tree import BASES, Tree

URDF_FILE = "model.urdf"
FRAMES_FILE = "frames.toml"
SETTINGS_KEYS = ("frames", "base", "mend_inertia", "allow_massless", "functions")
#: Every function a URDF model can generate, and those it generates unless ``functions`` says otherwise.
FUNCTIONS = (
    "mass_matrix",
    "bias_forces",
    "com",
    "frame_pose",
    "frame_jacobian",
    "frame_jdot_v",
    "inverse_dynamics",
    "forward_dynamics",
    "rnea_derivatives",
    "whole_body_terms",
)
DEFAULT_FUNCTIONS = FUNCTIONS[:6]
#: ``whole_body_terms(q, v)``'s outputs: the separate function each equals, and its output's name there.
WHOLE_BODY_TERMS = {
    "mass_matrix": "M",
    "bias_forces": "b",
    "frame_jacobian": "J",
    "frame_jdot_v": "Jdot_v",
    "com": "com",
}
#: The function the Cortex-M4 app runs per golden vector (``deploy``, ``run-target``): the first of these
#: the model generates, else its first function.
TICK_FUNCTIONS = ("forward_dynamics", "inverse_dynamics", "bias_forces")
#: What the floating base's entries of ``q`` and ``v`` mean (rbd's conventions: quaternion x, y, z, w;
#: velocities in the base frame), before the joints.
BASE_Q = ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw")
BASE_V = ("base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz")


@dataclass(frozen=True)
class Settings:
    """A model folder's ``frames.toml``: the frames (``None``: every leaf link), the base (``None``: read
    off the root link), the inertia mend, the massless opt-out and the functions to generate."""

    frames: list[str] | None = None
    allow_massless: bool = False
    functions: tuple[str, ...] = DEFAULT_FUNCTIONS
    base: str | None = None
    mend_inertia: bool = False


def leaf_links(tree: Tree) -> list[str]:
    return [link for link in tree.links if not tree.children[link]]


def read_settings(folder: Path) -> Settings:
    """``folder``'s ``frames.toml`` checked key by key (defaults when there is none)."""
    path = folder / FRAMES_FILE
    if not path.is_file():
        return Settings()
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise URDFError(f"{FRAMES_FILE}: {exc}") from None
    unknown = sorted(set(table) - set(SETTINGS_KEYS))
    if unknown:
        raise URDFError(f"{FRAMES_FILE}: unknown key '{unknown[0]}' (known: {', '.join(SETTINGS_KEYS)})")
    frames = table.get("frames")
    if frames is not None and (
        not isinstance(frames, list) or not frames or not all(isinstance(f, str) for f in frames)
    ):
        raise URDFError(f"{FRAMES_FILE}: 'frames' must be a non-empty list of link names")
    allow, mend = (_flag(table, key) for key in ("allow_massless", "mend_inertia"))
    base = table.get("base")
    if base is not None and base not in BASES:
        raise URDFError(f"{FRAMES_FILE}: 'base' must be {' or '.join(map(repr, BASES))}, not {base!r}")
    functions = table.get("functions", list(DEFAULT_FUNCTIONS))
    if not isinstance(functions, list) or not functions or not all(isinstance(f, str) for f in functions):
        raise URDFError(f"{FRAMES_FILE}: 'functions' must be a non-empty list of names (known: {', '.join(FUNCTIONS)})")
    unknown = [f for f in functions if f not in FUNCTIONS]
    if unknown:
        raise URDFError(f"{FRAMES_FILE}: unknown function '{unknown[0]}' (known: {', '.join(FUNCTIONS)})")
    if len(set(functions)) != len(functions):
        raise URDFError(f"{FRAMES_FILE}: 'functions' names a function twice")
    return Settings(frames, allow, tuple(functions), base, mend)


def _flag(table: dict, key: str) -> bool:
    value = table.get(key, False)
    if not isinstance(value, bool):
        raise URDFError(f"{FRAMES_FILE}: '{key}' must be true or false, not {value!r}")
    return value


def select_frames(settings: Settings, tree: Tree) -> list[str]:
    """The settings' frames checked against the tree's links, or every leaf link."""
    if settings.frames is None:
        return leaf_links(tree)
    unknown = [f for f in settings.frames if f not in tree.inertials]
    if unknown:
        raise URDFError(f"{FRAMES_FILE}: no link named {', '.join(unknown)}")
    return settings.frames


def _stacked(per_link: dict[str, ca.SX], frames: list[str]) -> ca.SX:
    return ca.vertcat(*(per_link[f] for f in frames))


def _functions(fb: TreeDynamics, frames: list[str], wanted: tuple[str, ...]) -> list[ca.Function]:
    """The functions named in ``wanted``, in that order."""
    q, v, a, tau = ca.SX.sym("q", fb.nq), ca.SX.sym("v", fb.nv), ca.SX.sym("a", fb.nv), ca.SX.sym("tau", fb.nv)

    def poses() -> ca.Function:
        both = [fb.frame_pose(q, f) for f in frames]
        positions = ca.vertcat(*(p.T for p, _ in both))
        rotations = ca.vertcat(*(ca.reshape(r.T, 1, 9) for _, r in both))  # row-major per frame
        return ca.Function("frame_pose", [q], [positions, rotations], ["q"], ["p", "R"])

    def jdot_v() -> ca.SX:
        """Every frame's ``Jdot v`` from one kinematics pass."""
        moving, _ = fb.motions(q, v, frames)
        return ca.vertcat(*(moving[f][3] for f in frames))

    def whole_body() -> ca.Function:
        """What a whole-body controller reads each tick, from one state in one pass over the tree
        (:meth:`TreeDynamics.whole_body`), where the separate functions each make their kinematics again."""
        wb = fb.whole_body(q, v, frames)
        terms = [
            wb.mass,
            wb.bias,
            _stacked(wb.jacobians, frames),
            ca.vertcat(*(wb.frames[f][3] for f in frames)),
            wb.com,
        ]
        return ca.Function("whole_body_terms", [q, v], terms, ["q", "v"], list(WHOLE_BODY_TERMS.values()))

    def derivatives() -> ca.Function:
        d_q, d_v = fb.rnea_derivatives(q, v, a)
        return ca.Function("rnea_derivatives", [q, v, a], [d_q, d_v], ["q", "v", "a"], ["dtau_dq", "dtau_dv"])

    makers = {
        "mass_matrix": lambda: ca.Function("mass_matrix", [q], [fb.mass_matrix(q)], ["q"], ["M"]),
        "bias_forces": lambda: ca.Function("bias_forces", [q, v], [fb.bias_forces(q, v)], ["q", "v"], ["b"]),
        "com": lambda: ca.Function("com", [q], [fb.com(q)], ["q"], ["com"]),
        "frame_pose": poses,
        "frame_jacobian": lambda: ca.Function(
            "frame_jacobian", [q], [_stacked(fb.frame_jacobians(q, frames), frames)], ["q"], ["J"]
        ),
        "frame_jdot_v": lambda: ca.Function("frame_jdot_v", [q, v], [jdot_v()], ["q", "v"], ["Jdot_v"]),
        "inverse_dynamics": lambda: ca.Function(
            "inverse_dynamics", [q, v, a], [fb.rnea(q, v, a)], ["q", "v", "a"], ["tau"]
        ),
        "forward_dynamics": lambda: ca.Function(
            "forward_dynamics", [q, v, tau], [fb.forward_dynamics(q, v, tau)], ["q", "v", "tau"], ["a"]
        ),
        "rnea_derivatives": derivatives,
        "whole_body_terms": whole_body,
    }
    return [makers[name]() for name in wanted]


def build(name: str, tree: Tree, frames: list[str], functions: tuple[str, ...] = DEFAULT_FUNCTIONS) -> ModelDef:
    fb = TreeDynamics(tree)
    made = _functions(fb, frames, functions)
    samplers = {f.name(): _sampler(fb, f.name_in()) for f in made}
    return ModelDef(
        name=name,
        functions=made,
        controllers=[],
        doc=f"{tree.base}-base dynamics of the URDF robot '{tree.name}' ({_joints(fb)}; frames: {', '.join(frames)})",
        samplers=samplers,
        coordinates={
            "q": [*(BASE_Q if fb.floating else ()), *fb.joint_names],
            "v": [*(BASE_V if fb.floating else ()), *fb.joint_names],
        },
        target_tick=_tick(name, made, samplers),
    )


def _tick_function(made: list[ca.Function]) -> ca.Function:
    by_name = {f.name(): f for f in made}
    return next((by_name[n] for n in TICK_FUNCTIONS if n in by_name), made[0])


def _tick(model: str, made: list[ca.Function], samplers: dict[str, Sampler]) -> TargetTick:
    """The target tick: one call of the tick function (see :data:`TICK_FUNCTIONS`) on sampled inputs,
    guarded as a controller's step is (``TargetTick.guards``: the generator writes ``<model>_tick``)."""
    f = _tick_function(made)
    return TargetTick(
        in_type=f"{model}_{f.name()}_in",
        out_type=f"{model}_{f.name()}_out",
        step=f"{model}_tick",
        reset="",
        inputs=[(n, f.numel_in(i)) for i, n in enumerate(f.name_in())],
        outputs=[(n, f.numel_out(i)) for i, n in enumerate(f.name_out())],
        sample=samplers[f.name()],
        header=f"{model}_tick.h",
        guards=f.name(),
    )


def _joints(fb: TreeDynamics) -> str:
    mimics = len(fb.tree.moving) - fb.nj
    return f"{fb.nj} joints" + (f", {mimics} mimic joints following them" if mimics else "")


def _sampler(fb: TreeDynamics, names: list[str]) -> Sampler:
    """On a floating base a unit quaternion; joint angles over a turn, standard normal velocities: only the
    inputs in ``names``."""

    def sample(rng: np.random.Generator) -> Inputs:
        base = []
        if fb.floating:
            quat = rng.normal(size=4)
            base = [rng.normal(size=3), quat / np.linalg.norm(quat)]
        q = np.concatenate([*base, rng.uniform(-np.pi, np.pi, fb.nj)])
        both: Inputs = {"q": q, "v": rng.normal(size=fb.nv), "a": rng.normal(size=fb.nv), "tau": rng.normal(size=fb.nv)}
        return {k: both[k] for k in names}

    return sample


def load(folder: Path) -> ModelDef:
    """The model in ``folder``: its URDF parsed once, with ``frames.toml``'s settings."""
    settings = read_settings(folder)
    tree = parse(
        folder / URDF_FILE,
        allow_massless=settings.allow_massless,
        base=settings.base,
        mend_inertia=settings.mend_inertia,
    )
    return build(folder.name, tree, select_frames(settings, tree), settings.functions)
