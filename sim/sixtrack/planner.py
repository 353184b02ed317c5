"""Desired trajectories of the six end points and the CoM, planned from a height map.

The planner sees the course only as a height map (what a lidar map gives) and a
2-D route (the waypoints an operator or a GPS survey gives). Along the route:

* the body keeps the drive pose :data:`DRIVE_THETA`: each end point keeps its
  drive-pose offset in the heading frame, and its height above the ground;
* "the ground" an end point follows is the height map closed over gaps a track
  spans (``bridge``), then its cone envelope: the upper envelope of the terrain
  with slopes no steeper than ``ramp_slope``. On flat ground it is the ground, so
  the end points ride at their fixed drive-pose height above it; at an obstacle
  it rises (or falls) along the obstacle's surface, starting before the edge,
  which is how a track drapes over it;
* with a turn pose (``turn_tilt``), in turns on flat ground the centre tracks
  tilt nose-up, so the machine turns on them rather than on its front and rear
  tracks, and the heading lead below uses the pose's own ``turn_icr_ahead``;
* with a climb pose (``climb_tilt``), while a step face lies under the rear half
  of the machine the centre tracks tilt nose-down, so the rear tracks keep a
  share of the weight and the traction to climb the edge;
* the body rolls with the plane through the ground under the end points and
  pitches as the machine rests on the ground: the lowest pose with every
  wheel on or above it (:meth:`Plan._attitude`);
* the plan is a path, not a clock: everything is a function of the route
  coordinate ``s``, with the fastest speed the machine's limits allow at each
  ``s`` (:mod:`sim.sixtrack.pace`, by TOPP-RA); the controller chooses how fast
  to advance ``s``, at most that;
* on curves the body's heading leads the route's tangent by the angle a
  skid-steered machine turns with: its instantaneous centre of rotation (the
  body point with no sideways speed) sits ``icr_ahead`` in front of the CoM, so
  the CoM slides outward of its heading, and a body held on the tangent either
  drifts off the route or fights the slide with a standing heading error. The
  CoM still follows the route; the heading (and the end points with it) is
  the route's tangent ``icr_ahead`` further on, turned in by about
  ``icr_ahead * kappa``;
* the end points' feed-forward velocity leaves out the share the body's planned
  roll and pitch give them: the terrain tips the body, not the belts or the
  flippers (:meth:`Plan._feed_forward`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from models.common.linalg import rot_rpy_np as rot_rpy
from models.sixtrack.params import N_LEGS, SixTrackParams
from sim.sixtrack import pace
from sim.sixtrack.pose import (
    belt_limited_speed,
    centre_tilted_theta,
    contour_bottom,
    drive_theta,
    end_points_b,
    level_points,
    turned,
    wheel_bottoms,
)
from sim.sixtrack.route import smooth_route
from sim.terrain import HeightMap


@dataclass(frozen=True)
class PlanConfig:
    turn_rate_max: float = 0.2  # [rad/s] for the speed limit on curves
    tilt_rate_max: float = 0.5  # [rad/s] the body's roll and pitch rates the terrain may impose
    flipper_accel: float = 5.0  # [rad/s^2] the flippers' angular acceleration the plan may ask
    grid: float = 0.1  # [m] the speed profile's grid along the route
    belt_use: float = 1.0  # share of the belt speed limit the plan may ask of the outer belt on curves
    corner: float = 2.0  # [m] how far before and after a waypoint the route starts to turn
    route_smooth: float = 0.4  # [m] length of the low-pass along the route (heading without kinks)
    accel: float = 2.0  # [m/s^2]
    ramp_slope: float = 0.6  # steepest envelope slope (31 degrees: a track meets a step edge already lifted)
    ramp_reach: float = 1.0  # [m] how far the envelope looks for an obstacle
    bridge: float = 0.5  # [m] gaps narrower than twice this are bridged (the track spans them)
    slow_margin: float = 0.5  # [m] ground within this of anything not flat is not counted as flat
    flat_tol: float = 0.03  # [m] envelope roughness still counted as flat
    #: [rad] turn pose (0: none): in a turn on flat ground the centre tracks tilt nose-up by this much.
    #: Their trailing ends, about 0.15 m behind the CoM, then reach below the front and rear tracks, so
    #: the machine turns on its centre tracks, next to its turning centre, instead of scrubbing on its
    #: front and rear ones. It balances on them like a see-saw, so its end points rock more
    turn_tilt: float = 0.0
    turn_kappa: float = 0.1  # [1/m] route curvature from which the whole tilt is used (less: a share)
    turn_blend: float = 1.0  # [m] the tilt is eased in and out over this length of route
    turn_icr_ahead: float = -0.09  # [m] icr_ahead in the turn pose (it turns about the centre tracks)
    #: [rad] climb pose (0: none): while a step face lies under the rear half of the machine, the centre
    #: tracks tilt nose-down by this much. In the drive pose the centre tracks carry the machine once
    #: they are on the step, and the rear tracks meet its edge nearly unloaded, without the traction to
    #: climb it: the machine stalls and the centre belts spin. Nose-down, the centre tracks' trailing
    #: ends rise, the rear tracks keep their share of the weight, and they climb under it
    climb_tilt: float = 0.25
    climb_height: float = 0.1  # [m] rise of the ground from the rear to the centre tracks for the whole tilt
    climb_face: float = 1.5  # steepest ground gradient still counted as a slope, not a step face
    climb_smooth: float = 0.2  # [m] low-pass on the climb pose along the route (a Gaussian this wide)
    #: share of the flippers' rate limit the plan may ask of them (the speed is lowered where the end
    #: points would move over the body faster); the rest is left to the feedback
    flipper_use: float = 1.0
    rest_smooth: float = 0.2  # [m] low-pass on the resting pitch along the route (a Gaussian this wide)
    ds: float = 0.02
    #: [m] how far ahead of the CoM the machine turns about. Identified from the simulated machine's
    #: turns: the least squares fit of the body's sideways speed to ``-icr_ahead * yaw rate`` over the
    #: level turning ticks of a run (each run's own figure is in its metrics as ``icr_ahead_m``)
    icr_ahead: float = 0.16


class Plan:
    """Desired end points ``pd(s)`` (18) along the route coordinate ``s``, their rates per metre, the
    desired CoM and the fastest the machine may drive, ``s_dot_max(s)`` (:mod:`sim.sixtrack.pace`)."""

    def __init__(self, p: SixTrackParams, hmap: HeightMap, waypoints: np.ndarray, cfg: PlanConfig | None = None):
        self.p = p
        self.cfg = cfg = cfg or PlanConfig()
        self.theta = drive_theta(p)
        self.env = hmap.closing(cfg.bridge).cone_envelope(cfg.ramp_slope, cfg.ramp_reach)
        self.hmap = hmap
        ends_b = end_points_b(p, self.theta[None, :])[0]
        self.height = float(-contour_bottom(p, self.theta))  # CoM above flat ground in the drive pose
        self.ends_b = ends_b  # end points in the body frame, drive pose
        xy = smooth_route(waypoints, cfg.ds, cfg.corner, cfg.route_smooth)
        d = np.gradient(xy, axis=0)
        self.psi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        self.xy = xy
        self.s = np.arange(len(xy)) * cfg.ds
        self.length = float(self.s[-1])
        #: body heading: the route's tangent where the ICR is (the ICR point moves along its heading)
        self.heading = np.interp(self.s + cfg.icr_ahead, self.s, self.psi)
        self.wheels_b = wheel_bottoms(p, self.theta)  # what the drive pose stands on, body frame
        attitude = self._attitude(xy, self.heading)
        ends, _ = self._poses(xy, self.heading, attitude, ends_b[None], np.array([self.height]))
        self.rough = self._roughness(ends[:, :, 0], ends[:, :, 1])
        reach = int(cfg.slow_margin / cfg.ds)
        #: route samples with nothing but flat ground within ``slow_margin``
        self.flat = ~(np.convolve(self.rough.astype(float), np.ones(2 * reach + 1), mode="same") > 0)
        #: per route sample: the centre tracks' nose-up tilt (positive in the turn pose, negative in the
        #: climb pose), and each end point's planned height over the envelope below it (what a flipper
        #: position controller holds)
        share = self._turn_share() if cfg.turn_tilt > 0.0 else np.zeros(len(self.s))
        climb = self._climb_share() if cfg.climb_tilt > 0.0 else np.zeros(len(self.s))
        self.centre_tilt = cfg.turn_tilt * share - cfg.climb_tilt * climb
        icr = (1.0 - share) * cfg.icr_ahead + share * cfg.turn_icr_ahead
        self.heading = np.interp(self.s + icr, self.s, self.psi)
        theta = centre_tilted_theta(p, self.centre_tilt)
        pose_b, height = end_points_b(p, theta), -contour_bottom(p, theta)
        self.clearance = height[:, None] + pose_b[:, :, 2]
        #: body (roll, pitch) per route sample
        self.tilt = self._attitude(xy, self.heading) if share.any() else attitude
        self.ends, self.com = self._poses(xy, self.heading, self.tilt, pose_b, height)
        rot = rot_rpy(np.column_stack([self.tilt, self.heading]))
        ends_body = np.einsum("nji,nmj->nmi", rot, self.ends - self.com[:, None, :])  # R^T (end - com)
        limits = pace.Limits(
            accel=cfg.accel,
            turn_rate=cfg.turn_rate_max,
            tilt_rate=cfg.tilt_rate_max,
            flipper_rate=cfg.flipper_use * p.flipper_rate_max,
            flipper_reach=p.T / 2,
            flipper_accel=cfg.flipper_accel,
        )
        path = {
            "heading": self.heading,
            "tilt": self.tilt,
            "flippers": pace.flipper_angles(p, ends_body, self.theta[0::2]),
            "over_body": np.append(np.max(np.linalg.norm(np.diff(ends_body, axis=0), axis=2), axis=1) / cfg.ds, 0.0),
            "belt": belt_limited_speed(p, np.abs(np.gradient(self.heading, self.s)), cfg.belt_use),
        }
        #: per route sample: the fastest the machine may drive there, ``s_dot_max`` [m/s]
        self.v = pace.profile(self.s, path, limits, cfg.grid)
        #: the time at each route sample driving at :attr:`v`: the course's bound at the machine's limits
        self.t = pace.duration(self.s, self.v)
        self.duration = float(self.t[-1])
        #: per segment between samples: the end points' feed-forward velocity per metre of route (see
        #: :meth:`at`)
        self.rate = self._feed_forward(np.diff(self.s))

    def _attitude(self, xy: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """Body (roll, pitch) along the route (N, 2), for the body heading ``psi``.

        Roll is the plane fitted (least squares) through the envelope heights under
        the six end points of the drive pose. Pitch is the machine's resting pitch:
        the one giving the lowest CoM with every wheel of every track on or above
        the envelope (searched on a grid of 0.01 rad about the fitted plane's, then
        smoothed over ``rest_smooth``). On a slope the two agree; across a short step
        the plane through the end points is nearly level while the machine rests
        nose-up on its centre tracks on top and its rear tracks below, and the
        flippers would have to make up the difference.
        """
        # the fit's points: the end points of a level body
        z_level = self.env.sample(*level_points(xy, psi, self.ends_b[None, :, 0], self.ends_b[None, :, 1]))
        fit = np.linalg.pinv(np.column_stack([np.ones(N_LEGS), self.ends_b[:, 0], self.ends_b[:, 1]]))
        coef = z_level @ fit.T  # (N, 3): height, slope along the heading, slope to the left
        pitch, roll = -np.arctan(coef[:, 1]), np.arctan(coef[:, 2])
        wheels = np.broadcast_to(self.wheels_b, (len(xy), *self.wheels_b.shape))

        def under(k: np.ndarray, tilt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Envelope under the wheels and the wheels' heights over the CoM at samples ``k``."""
            w = turned(np.column_stack([roll[k], tilt, psi[k]]), wheels[k])
            return self.env.sample(xy[k, 0:1] + w[..., 0], xy[k, 1:2] + w[..., 1]), w[..., 2]

        ground, _ = under(np.arange(len(xy)), np.zeros(len(xy)))
        uneven = np.ptp(ground, axis=1) > 1e-6  # on level ground the machine rests level
        k = np.flatnonzero(uneven)
        rest = np.where(uneven, pitch, 0.0)
        best = np.full(len(k), np.inf)
        for step in np.arange(-0.4, 0.4 + 1e-9, 0.01):
            env, wz = under(k, pitch[k] + step)
            com_z = np.max(env - wz, axis=1)  # the CoM as low as the wheels let it go
            lower = com_z < best - 1e-9
            best[lower], rest[k[lower]] = com_z[lower], pitch[k[lower]] + step
        rest = gaussian_filter1d(rest, self.cfg.rest_smooth / self.cfg.ds, mode="nearest", truncate=2.0)
        return np.column_stack([roll, rest])

    def _poses(
        self, xy: np.ndarray, psi: np.ndarray, tilt: np.ndarray, ends_b: np.ndarray, height: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Desired end points (N, 6, 3) and CoM (N, 3) along the route, for the body heading ``psi``,
        attitude ``tilt`` (N, 2: roll, pitch), the pose's body-frame end points ``ends_b`` and CoM
        height over flat ground ``height`` at each sample ((N, 6, 3) and (N,), or one pose for all:
        (1, 6, 3) and (1,)).

        The end points are the pose carried by the attitude, each at its clearance
        over the envelope below it. So on a side step the body rolls and the end
        points move in with it, as a rigid body must, instead of keeping level-body
        offsets it cannot reach.
        """
        b = turned(np.column_stack([tilt, psi]), np.broadcast_to(ends_b, (len(xy), N_LEGS, 3)))
        end_x, end_y = xy[:, 0:1] + b[..., 0], xy[:, 1:2] + b[..., 1]
        end_z = self.env.sample(end_x, end_y) + height[:, None] + ends_b[..., 2]
        com_z = np.mean(end_z - b[..., 2], axis=1)
        return np.stack([end_x, end_y, end_z], axis=2), np.column_stack([xy, com_z])

    def _roughness(self, end_x: np.ndarray, end_y: np.ndarray) -> np.ndarray:
        """Per route sample: does the terrain (not the envelope, which hides gaps) under the machine
        depart from flat? Sampled at the end points and along both track lines over the whole length
        of the machine, rear tracks' trailing ends included."""
        p = self.p
        half = max(abs(m[0]) for m in p.mounts) + p.L + p.T / 2 + p.r
        gauge = p.W / 2 + p.D
        u = np.linspace(-half, half, 13)
        fx = np.concatenate([u, u, u])[None, :]
        fy = np.concatenate([np.full(13, -gauge), np.zeros(13), np.full(13, gauge)])[None, :]
        lines_x, lines_y = level_points(self.xy, self.psi, fx, fy)
        foot_x, foot_y = np.hstack([end_x, lines_x]), np.hstack([end_y, lines_y])
        z = self.hmap.sample(foot_x, foot_y)
        zc = self.hmap.sample(self.xy[:, 0], self.xy[:, 1])
        spread = np.max(np.abs(z - zc[:, None]), axis=1)
        grad = np.abs(np.gradient(zc, self.cfg.ds))
        return (spread > self.cfg.flat_tol) | (grad > 0.05)

    def _climb_share(self) -> np.ndarray:
        """Per route sample, how much of the climb pose to take (0..1): the rise of the envelope from
        under the rear tracks to under the centre tracks (over ``climb_height``, capped at 1), where the
        ground between the rear tracks' trailing ends and the centre tracks' leading ends has a step
        face (steeper than ``climb_face``) under both track lines, smoothed over ``climb_smooth``. A
        slope the tracks drive up needs no such help, nor a step under one side only: the tracks of
        the other side stay on the ground and keep their load."""
        cfg, res = self.cfg, self.hmap.res
        wheels = self.wheels_b.reshape(N_LEGS, -1, 3)
        rear_x, centre_x = float(np.min(wheels[4:, :, 0])), float(np.max(wheels[2:4, :, 0]))
        mid_rear, mid_centre = float(np.mean(wheels[4:, :, 0])), float(np.mean(wheels[2:4, :, 0]))
        rise, face = np.zeros(len(self.s)), np.ones(len(self.s), dtype=bool)
        u = np.arange(rear_x, centre_x + res / 2, res)[None, :]
        for y in (float(wheels[2, 0, 1]), float(wheels[3, 0, 1])):  # the left and right track lines
            up = self.env.sample(*level_points(self.xy, self.psi, np.array([[mid_rear, mid_centre]]), y))
            rise += 0.5 * (up[:, 1] - up[:, 0])
            ground = self.hmap.sample(*level_points(self.xy, self.psi, u, y))
            face &= np.max(np.diff(ground, axis=1), axis=1) > cfg.climb_face * res
        share = np.clip(rise / cfg.climb_height, 0.0, 1.0) * face
        return gaussian_filter1d(share, cfg.climb_smooth / cfg.ds, mode="nearest", truncate=2.0)

    def _turn_share(self) -> np.ndarray:
        """Per route sample, how much of the turn pose to take (0..1): the route's curvature over
        ``turn_kappa`` (capped at 1) where the ground under the whole machine is flat for half a
        ``turn_blend`` either way, eased over ``turn_blend``; so the tilt is gone before any track
        reaches anything not flat, and back as soon as the last one has left it (within the slow
        margin: a bend right after an obstacle is taken in the pose, not scrubbed round in the
        drive pose)."""
        cfg = self.cfg
        box = np.ones(max(1, round(cfg.turn_blend / cfg.ds)))
        box /= box.size
        kappa = np.convolve(np.abs(np.gradient(self.psi, cfg.ds)), box, mode="same")
        flat_around = np.convolve(self.rough.astype(float), box, mode="same") == 0.0
        share = np.clip(kappa / cfg.turn_kappa, 0.0, 1.0) * flat_around
        return np.convolve(share, box, mode="same")

    def _feed_forward(self, dt: np.ndarray) -> np.ndarray:
        """The end points' velocity on each segment (N - 1, 6, 3) less the part the body's planned roll
        and pitch give them, per unit of the parameter whose step on each segment is ``dt`` (the route's
        metres, for the plan's ``rate``).

        The controller's inputs move the end points by driving the body along its
        own x axis, yawing it about its own z axis and turning the flippers, with
        the attitude held (:func:`models.sixtrack.kinematics.jac_system`). Roll and
        pitch are the terrain's doing: a track meeting a ramp tips the body as it
        climbs. Fed forward, the end points' share of a planned tip would be asked
        of the flippers, which would turn the tracks against the ground (a loaded
        rear track at a ramp's foot scrubs hard) and then see the body tip as well.
        So the rotation of the body frame between samples, less its part about the
        body's z axis, is taken out; the position error still holds every end point
        to its planned place, tip included.
        """
        rot = rot_rpy(np.column_stack([self.tilt, self.heading]))  # (N, 3, 3) body to world
        step = np.einsum("nij,nkj->nik", rot[1:], rot[:-1])  # R_{k+1} R_k^T, world frame
        omega = Rotation.from_matrix(step).as_rotvec() / dt[:, None]
        z_b = rot[:-1, :, 2]
        tip = omega - np.sum(omega * z_b, axis=1, keepdims=True) * z_b  # roll and pitch rates, world frame
        mid = 0.5 * (self.ends[1:] + self.ends[:-1]) - 0.5 * (self.com[1:] + self.com[:-1])[:, None, :]
        return np.diff(self.ends, axis=0) / dt[:, None, None] - np.cross(tip[:, None, :], mid)

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """``(pd, pd_s, com_desired, s_dot_max)`` at the route coordinate ``s`` (held at the ends of the
        route). ``pd_s`` is the feed-forward per metre of route: the end points' planned motion less the
        part of it the body's planned roll and pitch give them (:meth:`_feed_forward`), zero past the
        end; the controller multiplies it by the speed it chooses."""
        k = int(np.clip(np.searchsorted(self.s, s) - 1, 0, len(self.s) - 2))
        a = float(np.clip((s - self.s[k]) / (self.s[k + 1] - self.s[k]), 0.0, 1.0))
        pd = (1 - a) * self.ends[k] + a * self.ends[k + 1]
        rate = self.rate[k] if s < self.length else np.zeros_like(self.rate[k])
        com = (1 - a) * self.com[k] + a * self.com[k + 1]
        v = (1 - a) * self.v[k] + a * self.v[k + 1] if s < self.length else 0.0
        return pd.ravel(), rate.ravel(), com, float(v)

    def nearest(self, xy: np.ndarray) -> int:
        """Index of the route sample nearest to ``xy``."""
        return int(np.argmin(np.sum((self.xy - xy[None, :2]) ** 2, axis=1)))

    def foot(self, k: int, xy: np.ndarray) -> tuple[int, float]:
        """The foot of ``xy`` on the route next to sample ``k`` (the sample nearest to it): ``(j, a)``,
        the point ``a`` of the way from sample ``j`` to ``j + 1``; sample ``k`` itself where ``xy`` lies
        beyond both neighbouring segments (outside a corner, past an end)."""
        for j in (k, k - 1):
            if 0 <= j < len(self.s) - 1:
                seg = self.xy[j + 1] - self.xy[j]
                a = float(np.dot(xy[:2] - self.xy[j], seg) / np.dot(seg, seg))
                if 0.0 <= a <= 1.0:
                    return j, a
        return min(k, len(self.s) - 2), float(k == len(self.s) - 1)
