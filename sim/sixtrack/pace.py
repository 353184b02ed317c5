"""The fastest the six-track machine can follow a planned path: a speed profile ``s_dot_max(s)`` by
time-optimal path parametrisation (TOPP-RA, the ``toppra`` package).

The path is the plan's, sampled along the route coordinate ``s`` (metres of the CoM's route). Along it
the machine has to change these coordinates, each within its own rate (and some within an
acceleration) limit:

* ``s`` itself: the outer belt runs at ``v (1 + |dpsi/ds| B / 2)``, at most ``belt_use`` of the belt
  speed limit, and the speed changes at most ``accel``;
* the heading ``psi``: at most ``turn_rate_max``;
* the body's roll and pitch, which the terrain imposes: at most ``tilt_rate_max`` (the suspension and
  the flippers have to follow them);
* each end point's motion over the body: at most what ``flipper_use`` of the flipper rate limit gives
  an end point turning about its joint at ``T / 2``; and each flipper's angle (the end point's angle
  about its flipper joint, the cantilever at its drive angle) changes at most ``flipper_accel``.

TOPP-RA gives the fastest ``s_dot`` at every grid point that keeps all of them and can still stop at
the end. A controller may go slower anywhere (below a profile the limits still hold) and must not go
faster.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import toppra as ta
from scipy.ndimage import minimum_filter1d

from base.errors import BadValueError
from models.sixtrack.params import N_LEGS, SixTrackParams

#: The profile's floor [m/s]: where every limit allows less (an end point that must move over the body
#: faster than the flippers turn), the machine still creeps on, and the controller's error law waits.
CREEP = 0.02
#: A coordinate without a rate or an acceleration limit gets these (TOPP-RA takes one per coordinate).
FREE_RATE = 1e3
FREE_ACCEL = 1e3


@dataclass(frozen=True)
class Limits:
    """The machine's limits along a path (see the module's docstring)."""

    accel: float  # [m/s^2]
    turn_rate: float  # [rad/s]
    tilt_rate: float  # [rad/s]
    flipper_rate: float  # [rad/s], the share the plan may use
    flipper_reach: float  # [m] from a flipper joint to its end point
    flipper_accel: float  # [rad/s^2]


def flipper_angles(p: SixTrackParams, ends_b: np.ndarray, cantilever: np.ndarray) -> np.ndarray:
    """Each end point's angle about its flipper joint (N, 6), for the body-frame end points ``ends_b``
    (N, 6, 3) with each cantilever at its angle ``cantilever`` (6,), unwrapped along the samples."""
    mounts = np.array(p.mounts)
    # the leg plane's coordinates (kinematics.leg_end_point): x forward, y down the body's z axis
    lx = ends_b[..., 0] - mounts[:, 0] - p.L * np.cos(cantilever)
    ly = -(ends_b[..., 2] - mounts[:, 2]) - p.L * np.sin(cantilever)
    return np.unwrap(np.arctan2(ly, lx), axis=0)


def profile(s: np.ndarray, coords: dict[str, np.ndarray], lim: Limits, grid: float) -> np.ndarray:
    """``s_dot_max`` at each of the route samples ``s`` (N,), from the path's ``coords`` per sample:
    ``heading`` (N,), ``tilt`` (N, 2: roll, pitch), ``flippers`` (N, 6), ``over_body`` (N,), the
    fastest an end point moves over the body per metre of route, and ``belt`` (N,), the speed at which
    the outer belt reaches its share of the belt speed limit."""
    step = max(1, round(grid / float(s[1] - s[0])))
    at = np.unique(np.append(np.arange(0, len(s), step), len(s) - 1))
    way = np.column_stack([s, coords["heading"], coords["tilt"], coords["flippers"]])[at]
    if not np.all(np.isfinite(way)):
        raise BadValueError("the plan's path has non-finite coordinates: no speed profile")
    path = ta.SplineInterpolator(s[at], way)
    n = way.shape[1]
    # the end points' speed over the body, a limit on the speed itself (each end point's motion per
    # metre is given); the steps on either side of a sample count
    per_metre = np.maximum(coords["over_body"], np.roll(coords["over_body"], 1))
    top = np.minimum(coords["belt"], lim.flipper_rate * lim.flipper_reach / np.maximum(per_metre, 1e-6))
    # TOPP-RA keeps the limits at its grid points, and sd^2 runs linearly between them: each grid
    # point takes the tightest limit of the samples around it
    top = minimum_filter1d(top, 2 * step + 1, mode="nearest")

    def velocity(x: float) -> np.ndarray:
        v = np.empty((n, 2))
        v[0] = float(np.interp(x, s, top))
        v[1] = lim.turn_rate
        v[2:4] = lim.tilt_rate
        v[4:] = FREE_RATE  # the end points' speed over the body bounds them (in ``top``)
        v[:, 0] = -v[:, 1]
        return v

    acc = np.full((n, 2), FREE_ACCEL)
    acc[0], acc[4 : 4 + N_LEGS] = lim.accel, lim.flipper_accel
    acc[:, 0] = -acc[:, 1]
    algo = ta.algorithm.TOPPRA(
        [ta.constraint.JointVelocityConstraintVarying(velocity), ta.constraint.JointAccelerationConstraint(acc)],
        path,
        gridpoints=s[at],
        parametrizer="ParametrizeConstAccel",
    )
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise BadValueError("no speed profile keeps the machine's limits along this plan (TOPP-RA failed)")
    # between grid points TOPP-RA accelerates at a constant rate: sd^2 is linear in s there
    return np.maximum(np.sqrt(np.interp(s, s[at], sd**2)), CREEP)


def duration(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The time at each route sample driving at ``v`` (N,) between samples, from 0."""
    dt = np.diff(s) / np.maximum(0.5 * (v[1:] + v[:-1]), 1e-3)
    return np.concatenate([[0.0], np.cumsum(dt)])
