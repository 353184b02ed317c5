"""Render the six-track URDF from ``params.toml`` (for PyBullet and other simulators).

The kinematic tree mirrors :func:`models.sixtrack.kinematics.leg_end_point`:
``body -> cantilever_i`` (revolute about +y at mount ``m_i``) ``-> track_i``
(revolute about +y at ``(L, s_i D, 0)`` with a constant pitch ``delta``)
``-> end_i`` (fixed at ``(T/2, 0, 0)``). The origin of ``end_i`` is the
model's end point, so URDF forward kinematics equals ``end_points_body``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from codegen.render import render_from
from models.sixtrack.params import N_LEGS, SixTrackParams, load_params

HERE = Path(__file__).resolve().parent
TEMPLATE = "sixtrack.urdf.jinja"

#: Cross-section (y, z) of the cantilever beam [m] (visual and inertia only).
CANTILEVER_SECTION = (0.06, 0.06)
#: Lateral width of a track unit [m] (visual and inertia only).
TRACK_WIDTH = 0.1
#: Mass [kg] and principal inertia [kg m^2] of the massless-in-spirit end-point links.
END_MASS = 1e-3
END_INERTIA = 1e-9
#: Joint limits: wide enough for any angle in [-pi, pi].
JOINT_LIMIT = 3.2
JOINT_EFFORT = 1e4
JOINT_VELOCITY = 100.0
#: Simulation URDF only: the belt contour of each track as collision cylinders, evenly spaced
#: from the rear wing wheel (-T/2) to the front one (+T/2). The end cylinders have the wing-wheel
#: radius r, the inner ones the track wheel radius R; neighbours overlap, so the contour is
#: unbroken. The simulator drives the belt over this contour (see ``sim.sixtrack.robot``).
WHEELS_PER_TRACK = 5
WHEEL_WIDTH = 0.1


def fmt(x: float) -> str:
    """Shortest round-trip decimal of ``x`` (no rounding error in the URDF)."""
    return repr(float(x))


def fmt_vec(v: Sequence[float]) -> str:
    """Space-separated round-trip decimals, as URDF ``xyz``/``rpy``/``size`` attributes want."""
    return " ".join(fmt(x) for x in v)


def box_inertia(mass: float, size: Sequence[float]) -> dict[str, str]:
    """Principal inertia of a solid box of ``size`` (x, y, z) about its centre, formatted."""
    sx, sy, sz = size
    return {
        "ixx": fmt(mass / 12.0 * (sy**2 + sz**2)),
        "iyy": fmt(mass / 12.0 * (sx**2 + sz**2)),
        "izz": fmt(mass / 12.0 * (sx**2 + sy**2)),
    }


def wheel_layout(p: SixTrackParams) -> list[tuple[float, float]]:
    """(x along the track from the flipper joint, radius) of each simulated wheel, rear to front."""
    n = WHEELS_PER_TRACK
    xs = [-p.T / 2 + p.T * k / (n - 1) for k in range(n)]
    return [(x, p.r if k in (0, n - 1) else p.R) for k, x in enumerate(xs)]


def _wheels(p: SixTrackParams) -> list[dict[str, object]]:
    return [
        {"k": k, "xyz": fmt_vec((x, 0.0, 0.0)), "radius": fmt(radius), "width": fmt(WHEEL_WIDTH)}
        for k, (x, radius) in enumerate(wheel_layout(p))
    ]


def _context(p: SixTrackParams, wheels: bool = False) -> dict[str, object]:
    cant_size = (p.L, *CANTILEVER_SECTION)
    track_size = (p.T, TRACK_WIDTH, 2.0 * p.R)
    legs = []
    for i in range(1, N_LEGS + 1):
        s = p.lateral_sign(i)
        legs.append(
            {
                "i": i,
                "mount": fmt_vec(p.mounts[i - 1]),
                "flipper_xyz": fmt_vec((p.L, s * p.D, 0.0)),
            }
        )
    return {
        "body": {
            "mass": fmt(p.body_mass),
            "size": fmt_vec(p.body_size),
            "inertia": box_inertia(p.body_mass, p.body_size),
        },
        "cantilever": {
            "mass": fmt(p.cantilever_mass),
            "size": fmt_vec(cant_size),
            "com": fmt_vec((p.L / 2.0, 0.0, 0.0)),
            "inertia": box_inertia(p.cantilever_mass, cant_size),
        },
        "track": {
            "mass": fmt(p.track_mass),
            "size": fmt_vec(track_size),
            "inertia": box_inertia(p.track_mass, track_size),
        },
        "end": {
            "mass": fmt(END_MASS),
            "inertia": fmt(END_INERTIA),
            "xyz": fmt_vec((p.T / 2.0, 0.0, 0.0)),
            "radius": fmt(p.r),
        },
        "flipper_rpy": fmt_vec((0.0, p.delta, 0.0)),
        "limit": {
            "lower": fmt(-JOINT_LIMIT),
            "upper": fmt(JOINT_LIMIT),
            "effort": fmt(JOINT_EFFORT),
            "velocity": fmt(JOINT_VELOCITY),
        },
        "legs": legs,
        "wheels": _wheels(p) if wheels else [],
    }


def render_urdf(p: SixTrackParams | None = None, wheels: bool = False) -> str:
    """URDF text of the six-track robot.

    Args:
        p: Parameters; ``params.toml`` beside this module when ``None``.
        wheels: Give each track the collision contour of its belt wheels (for simulation)
            instead of a plain box.

    Returns:
        The URDF document.
    """
    params = load_params() if p is None else p
    return render_from(HERE, TEMPLATE, **_context(params, wheels))


def write_urdf(path: str | Path, p: SixTrackParams | None = None, wheels: bool = False) -> Path:
    """Render the URDF and write it to ``path``.

    Args:
        path: Destination file; parent folders are created.
        p: Parameters; ``params.toml`` beside this module when ``None``.
        wheels: See :func:`render_urdf`.

    Returns:
        The written path.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render_urdf(p, wheels))
    return out
