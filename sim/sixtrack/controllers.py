"""The controllers driven against the simulation: ours from the generated C, and two baselines.

Every controller sees the same :class:`~sim.sixtrack.robot.State` and the same
:class:`~sim.sixtrack.planner.Plan`, and returns belt speeds ``(vr, vl)`` and six
flipper rates. ``unified`` calls the generated ``sixtrack_ctrl_step`` through the
runtime loader; nothing of it is re-implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.sixtrack import NO_CAP
from models.sixtrack.params import N_LEGS, SixTrackParams
from runtime.loader import Library
from sim.sixtrack.baselines import MANUAL_POSES, leg_height_target, terrain_class
from sim.sixtrack.planner import Plan
from sim.sixtrack.robot import State


@dataclass
class Command:
    vr: float
    vl: float
    flipper_rates: np.ndarray
    status: int = 0
    info: dict[str, np.ndarray] = field(default_factory=dict)


class Unified:
    """The generated controller; ``slip_gain`` 1 compensates the measured slip, 0 ignores it.

    It sets its own pace: the C step's memory holds its place ``s`` on the plan, and each step it is
    given the plan there (:meth:`Plan.at`) and ``cap``, the most it may drive at (``None``: the
    machine's limits alone), and chooses its speed itself."""

    name = "unified"

    def __init__(self, lib: Library, plan: Plan, dt: float, slip_gain: float = 1.0, cap: float | None = None):
        self.ctrl = lib.controllers["ctrl"]
        self.ctrl.reset()
        self.plan = plan
        self.dt = dt
        self.slip_gain = slip_gain
        self.cap = NO_CAP if cap is None else cap
        #: the inputs of the last step, as the C step received them (for replay checks)
        self.last_inputs: dict[str, np.ndarray | float] = {}

    def inputs(self, s: State) -> dict[str, np.ndarray | float]:
        pd, pd_s, com_d, sd_max = self.plan.at(float(self.ctrl.memory()["s"]))
        return {
            "pos": s.pos,
            "rpy": s.rpy,
            "vel": s.vel,
            "omega_z": float(s.omega_body[2]),
            "theta": s.theta,
            "dtheta_p": s.dtheta[0::2],
            "belt": s.belt,
            "pd": pd,
            "pd_s": pd_s,
            "com_d": com_d,
            "sd_max": sd_max,
            "sd_cap": self.cap,
            "dt": self.dt,
            "slip_gain": self.slip_gain,
        }

    def step(self, s: State) -> Command:
        x = self.last_inputs = self.inputs(s)
        status, out = self.ctrl.step(**x)
        u = out["u"]
        return Command(float(u[0]), float(u[1]), u[2:].copy(), status, out)


class Decoupled:
    """Prior art: a 2-D path tracker on the body plus independent flipper position controllers.

    Body: pure pursuit on the route at a constant cruise speed (the route's
    point ``lookahead`` ahead sets the curvature, the skid-steer split turns it
    into belt speeds; both settings come from the tune, :mod:`sim.sixtrack.tune`).
    Flippers: each one, on its own, servoes its angle to the angle that puts
    its end point at the planned height above the terrain a little ahead of it
    (``flip_lookahead``), computed from the current body attitude and
    cantilever angle (per-leg inverse kinematics), with a proportional law.
    Neither loop knows the other.
    """

    name = "decoupled"

    def __init__(
        self,
        p: SixTrackParams,
        plan: Plan,
        cruise: float,
        lookahead: float,
        k_flip: float = 2.0,
        flip_lookahead: float = 0.3,
    ):
        self.p, self.plan = p, plan
        self.cruise, self.lookahead, self.k_flip = cruise, lookahead, k_flip
        self.flip_lookahead = flip_lookahead

    def _track(self, s: State) -> tuple[float, float]:
        plan, p = self.plan, self.p
        k = plan.nearest(s.pos)
        j = min(len(plan.s) - 1, k + int(self.lookahead / plan.cfg.ds))
        goal = plan.xy[j]
        yaw = s.rpy[2]
        dx, dy = goal - s.pos[:2]
        lx = np.cos(yaw) * dx + np.sin(yaw) * dy
        ly = -np.sin(yaw) * dx + np.cos(yaw) * dy
        d2 = max(lx * lx + ly * ly, 1e-6)
        v = self.cruise if plan.s[k] < plan.length - 0.3 else 0.0
        if lx < 0:  # goal behind: turn on the spot towards it
            v = 0.0
        kappa = 2.0 * ly / d2
        w = float(np.clip(v * kappa, -0.4, 0.4)) if v > 0 else float(np.clip(1.2 * np.arctan2(ly, lx), -0.4, 0.4))
        return belts(p, v, w)

    def step(self, s: State) -> Command:
        vr, vl = self._track(s)
        targets = flipper_targets(self.p, self.plan, s, self.flip_lookahead)
        rates = self.k_flip * (targets - s.theta[1::2])
        return Command(vr, vl, rates)


def belts(p: SixTrackParams, v: float, w: float) -> tuple[float, float]:
    """Belt speeds ``(vr, vl)`` for forward speed ``v`` and yaw rate ``w``, scaled together to the belt
    speed limit when one would exceed it (so the turn's curvature is kept: the machine clips each
    belt on its own, which would straighten the turn)."""
    vr, vl = v + w * p.B / 2, v - w * p.B / 2
    scale = max(1.0, abs(vr) / p.v_track_max, abs(vl) / p.v_track_max)
    return vr / scale, vl / scale


def flipper_targets(p: SixTrackParams, plan: Plan, s: State, lookahead: float) -> np.ndarray:
    """Per leg: the flipper angle putting the end point at the planned height over the terrain ahead."""
    k = plan.nearest(s.pos)
    return np.array([leg_height_target(p, plan, s, i, k, lookahead) for i in range(N_LEGS)])


class Manual:
    """A scripted operator: a fixed speed, flipper poses chosen by terrain class, a reaction delay.

    The operator steers by eye towards a point on the route ahead, in coarse
    steps, and sees the terrain under the front of the machine; when the class
    of terrain there changes (flat, step up, step down, gap, slope), they switch
    all flippers to the pose for that class after ``delay_s``.
    """

    name = "manual"

    def __init__(self, p: SixTrackParams, plan: Plan, speed: float, delay_s: float = 0.8, k_flip: float = 2.0):
        self.p, self.plan = p, plan
        self.speed, self.delay, self.k_flip = speed, delay_s, k_flip
        self.pending: list[tuple[float, str]] = []
        self.mode = "flat"
        self.seen = "flat"
        self.poses = {name: make(p)[1::2] for name, make in MANUAL_POSES.items()}  # flipper angles

    def step(self, s: State) -> Command:
        cls = terrain_class(self.plan, s)
        if cls != self.seen:
            self.seen = cls
            self.pending.append((s.t + self.delay, cls))
        while self.pending and self.pending[0][0] <= s.t:
            self.mode = self.pending.pop(0)[1]
        plan = self.plan
        k = plan.nearest(s.pos)
        j = min(len(plan.s) - 1, k + int(2.0 / plan.cfg.ds))
        dx, dy = plan.xy[j] - s.pos[:2]
        err = np.arctan2(dy, dx) - s.rpy[2]
        err = (err + np.pi) % (2 * np.pi) - np.pi
        w = 0.3 * np.round(np.clip(err / 0.25, -1, 1))  # coarse stick: full left, none, full right
        v = self.speed if plan.s[k] < plan.length - 0.3 else 0.0
        if abs(err) > 0.8:
            v = 0.0
        rates = self.k_flip * (self.poses[self.mode] - s.theta[1::2])
        return Command(*belts(self.p, v, w), rates)
