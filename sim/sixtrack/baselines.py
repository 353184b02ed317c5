"""The baselines' helpers over a plan: a leg's flipper angle for a planned height, the terrain class
the scripted operator reacts to, and its flipper poses per class."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from models.common.linalg import rot_rpy_np as rot_rpy
from models.sixtrack.params import N_LEGS, SixTrackParams
from sim.sixtrack.planner import Plan
from sim.sixtrack.pose import DRIVE_TILT, drive_theta
from sim.sixtrack.robot import State


def leg_height_target(p: SixTrackParams, plan: Plan, s: State, i: int, k: int, lookahead: float = 0.0) -> float:
    """Flipper angle of leg ``i`` putting its end point at the planned height over the terrain ahead of it
    (the height planned at route sample ``k``, the machine's).

    The terrain height is read ``lookahead`` metres ahead of the end point along
    the body's heading, so the flipper starts moving before the obstacle.

    The end point's height is ``J_z + (T/2)(a cos q + b sin q)`` for the flipper
    joint position ``J`` and the body rotation; solving for ``q`` gives two
    angles, and the one nearer the current flipper angle is taken.
    """
    rot = rot_rpy(s.rpy)
    th1, th2 = s.theta[2 * i], s.theta[2 * i + 1]
    mount = np.array(p.mounts[i])
    joint = s.pos + rot @ (mount + np.array([p.L * np.cos(th1), p.lateral_sign(i + 1) * p.D, -p.L * np.sin(th1)]))
    end_now = s.ends[i]
    yaw = s.rpy[2]
    ahead = (end_now[0] + lookahead * np.cos(yaw), end_now[1] + lookahead * np.sin(yaw))
    z_target = float(plan.env.sample(*ahead)) + plan.clearance[k, i]
    a, b = rot[2, 0], -rot[2, 2]
    amp = float(np.hypot(a, b))
    c = np.clip((z_target - joint[2]) / (p.T / 2) / amp, -1.0, 1.0)
    phi = float(np.arctan2(b, a))
    q_now = th1 + th2 + p.delta
    cands = [phi + np.arccos(c), phi - np.arccos(c)]
    q = min(cands, key=lambda x: abs((x - q_now + np.pi) % (2 * np.pi) - np.pi))
    q = q_now + (q - q_now + np.pi) % (2 * np.pi) - np.pi
    return float(q - th1 - p.delta)


def terrain_class(plan: Plan, s: State, near: float = 0.6, far: float = 2.2) -> str:
    """What an operator sees ahead of the machine: ``flat``, ``step_up``, ``step_down``, ``gap`` or ``slope``."""
    yaw = s.rpy[2]
    d = np.linspace(near, far, 24) + plan.ends_b[0, 0]
    xs = s.pos[0] + np.cos(yaw) * d
    ys = s.pos[1] + np.sin(yaw) * d
    ahead = plan.hmap.sample(xs, ys)
    here = float(
        plan.hmap.sample(s.pos[0] + np.cos(yaw) * plan.ends_b[0, 0], s.pos[1] + np.sin(yaw) * plan.ends_b[0, 0])
    )
    rise = ahead - here
    grade = np.abs(np.diff(ahead)) / (d[1] - d[0])
    if np.max(rise) > 0.12 and np.max(grade) > 1.5:
        return "step_up"
    if np.min(rise) < -0.12:
        dip = int(np.argmin(rise))
        return "gap" if np.max(rise[dip:]) > -0.05 else "step_down"
    if abs(s.rpy[1]) > np.radians(8) or np.max(np.abs(rise)) > 0.12:
        return "slope"
    return "flat"


def _pose(front_q: float, centre_q: float, rear_q: float) -> Callable[[SixTrackParams], np.ndarray]:
    def make(p: SixTrackParams) -> np.ndarray:
        base = drive_theta(p)
        th = base.copy()
        for i in range(N_LEGS):
            q = front_q if i < 2 else centre_q if i < 4 else rear_q
            th[2 * i + 1] = q - th[2 * i] - p.delta
        return th

    return make


#: The operator's flipper poses per terrain class: track inclinations (front, centre, rear), negative
#: nose-up. Up a step the front tracks reach up; over a gap all lie flat. Down a step the front tracks
#: reach down and the rear tracks push the tail up: with the rear tracks flat, a machine whose front
#: has passed the top of a step shorter than itself hangs its centre tracks on the step's edge and
#: spins its belts there (the operator sees the drop beyond the step before the centre is over it).
MANUAL_POSES = {
    "flat": _pose(-DRIVE_TILT, 0.0, DRIVE_TILT),
    "step_up": _pose(-0.8, -0.6, 0.3),
    "step_down": _pose(0.45, 0.0, 0.35),
    "gap": _pose(0.0, 0.0, 0.0),
    "slope": _pose(-0.1, 0.0, 0.05),
}
