"""The machine's poses and their geometry: the drive pose, tilted centre tracks, end points, wheel
bottoms and the belt contour's lowest points, and the belt speed a curve allows."""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.common.linalg import rot_rpy_np as rot_rpy
from models.sixtrack import kinematics as kin
from models.sixtrack.params import N_LEGS, SixTrackParams
from sim.sixtrack.urdf import wheel_layout

#: Drive pose: every track points forward, so every controlled end point is a track's leading end
#: (the end that meets an obstacle first and must be held up over a gap). The front tracks are tilted
#: nose-up and the rear tracks nose-down by ``DRIVE_TILT``, the centre tracks are flat. A tilted track
#: reaches about 2 cm lower than a flat one on the same joint, so on flat ground the machine stands on
#: its front and rear tracks with the centre ones just clear, and in a turn it rocks onto one diagonal
#: pair (inner front, outer rear). Turns then scrub on tracks far from the turning centre, so the
#: belts slip hard in them. Each run's metrics give the ``load_share``. Hence the turn pose
#: (:attr:`PlanConfig.turn_tilt`).
DRIVE_TILT = 0.12


def drive_theta(p: SixTrackParams) -> np.ndarray:
    """Joint angles of the drive pose (cantilevers 0.6 rad below the horizontal, forward or back: the
    body rides high enough to clear a step's edge while the tracks climb it)."""
    th1 = 0.6
    front = (th1, -DRIVE_TILT - th1 - p.delta)
    centre = (th1, -th1 - p.delta)
    rear = (np.pi - th1, DRIVE_TILT - (np.pi - th1) - p.delta)
    return np.array([*front, *front, *centre, *centre, *rear, *rear])


def belt_limited_speed(p: SixTrackParams, kappa: np.ndarray, share: float = 1.0) -> np.ndarray:
    """The fastest the centre may move on a route of curvature ``kappa`` [1/m] with the outer belt,
    which runs at ``v (1 + kappa B / 2)``, at ``share`` of the belt speed limit [m/s]."""
    return share * p.v_track_max / (1 + kappa * p.B / 2)


def centre_tilted_theta(p: SixTrackParams, tilt: np.ndarray) -> np.ndarray:
    """The drive pose with the centre tracks tilted nose-up by ``tilt`` (one pose per value: (N, 12)):
    positive in the turn pose, negative (nose-down) in the climb pose."""
    th = np.tile(drive_theta(p), (len(tilt), 1))
    th[:, [5, 7]] -= np.asarray(tilt)[:, None]  # the centre legs' flipper joints
    return th


def _fk(p: SixTrackParams) -> ca.Function:
    th = ca.SX.sym("theta", 2 * N_LEGS)
    return ca.Function("fk", [th], [kin.end_points(p, th)])


def end_points_b(p: SixTrackParams, theta: np.ndarray) -> np.ndarray:
    """End points in the body frame, (N, 6, 3), of the poses ``theta`` (N, 12)."""
    pts = np.array(_fk(p).map(len(theta))(theta.T))  # (18, N)
    return pts.T.reshape(len(theta), N_LEGS, 3)


def wheel_bottoms(p: SixTrackParams, theta: np.ndarray) -> np.ndarray:
    """Lowest point of every wheel of every belt contour in the body frame (the points a level body
    stands on), for a pose (12,) or for each of N poses (N, 12): (..., 6 * wheels, 3)."""
    theta = np.asarray(theta, dtype=float)
    pts = []
    for i in range(N_LEGS):
        th1, th2 = theta[..., 2 * i], theta[..., 2 * i + 1]
        q = th1 + th2 + p.delta
        mx, my, mz = p.mounts[i]
        jx, jz = mx + p.L * np.cos(th1), mz - p.L * np.sin(th1)
        for x, radius in wheel_layout(p):
            pts.append(np.stack(np.broadcast_arrays(jx + x * np.cos(q), my, jz - x * np.sin(q) - radius), axis=-1))
    return np.stack(pts, axis=-2)


def contour_bottom(p: SixTrackParams, theta: np.ndarray) -> np.ndarray:
    """Lowest point of all belt contours in the body frame (the ground, for a level body), for a pose
    (12,) or for each of N poses (N, 12)."""
    return np.min(wheel_bottoms(p, theta)[..., 2], axis=-1)


def level_points(xy: np.ndarray, psi: np.ndarray, fx: np.ndarray | float, fy: np.ndarray | float) -> np.ndarray:
    """World (x, y) of the points ``(fx, fy)`` of a level body at ``xy`` heading ``psi`` (N samples;
    ``fx``, ``fy`` broadcast against (N, 1)): (2, N, M)."""
    c, s_ = np.cos(psi)[:, None], np.sin(psi)[:, None]
    return np.stack(np.broadcast_arrays(xy[:, 0:1] + c * fx - s_ * fy, xy[:, 1:2] + s_ * fx + c * fy))


def turned(rpy: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Body-frame offsets ``e`` (N, M, 3) in the world frame, for the body attitudes ``rpy`` (N, 3)."""
    return np.einsum("nij,nmj->nmi", rot_rpy(rpy), e)
