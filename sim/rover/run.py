"""Closed loop: the simulated rover under the generated ``rover_ctrl_step``, sensed like the real robot.

Every controller period (``Ts`` = 0.1 s, with the positioning fix) the sensors are read: the rear
axle centre's position with 1 cm noise per axis (RTK-grade), the heading (drift-free, 0.1 degree
noise, as an inertial/GNSS fusion gives), the gyro's yaw rate (0.002 rad/s noise), the steering
actuator's angle and the rear wheels' speed (the encoders). The fix is projected on the path for
``(s, y, theta)`` and the curvature here and ``v steer_lookahead`` ahead; the generated step returns the
steering and speed commands, held until the next period. Physics runs at 500 Hz; the truth's contact
forces (LLT, lift-off) are averaged over each period, as a load cell sampled at 10 Hz would give them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from base.errors import UnknownNameError
from models.rover.params import RoverParams, load_params
from runtime.host import host_library
from runtime.loader import Library
from sim.loop import Plant, drive
from sim.rover.paths import Path
from sim.rover.traversability import HeightGrid
from sim.rover.vehicle import Ground, Rover, contact_llt, load_sim_params
from sim.terrain import Terrain
from sim.world import World

PHYSICS_HZ = 500
GPS_NOISE_M = 0.01
HEADING_NOISE_RAD = np.radians(0.1)
GYRO_NOISE = 0.002
#: A wheel is off the ground when its normal force (averaged over a period) is below this [N].
LIFT_N = 1.0
#: The chassis has rolled over past this roll angle [rad].
ROLLOVER_RAD = np.radians(45.0)

#: Sideslip estimates count as converged this far into a curve [m].
STEADY_M = 8.0
#: Controller variants: (sliding, limiter) flags of the generated step.
VARIANTS = {"adaptive": (1.0, 1.0), "classic": (0.0, 1.0), "nolimit": (1.0, 0.0)}


@dataclass(frozen=True)
class Scenario:
    name: str
    doc: str
    path: Path
    ground: Ground
    v_des: float
    llt_limit: float
    skip_m: float = 10.0  # tracking errors count after this much of the path (convergence)
    terrain: Terrain = field(default_factory=lambda: Terrain((), (-30.0, 60.0, -30.0, 30.0)))
    grid: HeightGrid | None = None  # a height map laid over the floor as a heightfield
    v_profile: np.ndarray | None = None  # desired speed per path point (else v_des everywhere)


@dataclass
class Log:
    t: list[float] = field(default_factory=list)
    s: list[float] = field(default_factory=list)
    lat_err: list[float] = field(default_factory=list)  # true lateral error of the rear axle centre
    surface: list[str] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    v_cmd: list[float] = field(default_factory=list)
    v_max: list[float] = field(default_factory=list)
    delta_cmd: list[float] = field(default_factory=list)
    delta: list[float] = field(default_factory=list)
    alpha_true: list[np.ndarray] = field(default_factory=list)
    alpha_est: list[np.ndarray] = field(default_factory=list)
    c_est: list[np.ndarray] = field(default_factory=list)
    llt_contact: list[float] = field(default_factory=list)  # LLT of the period's mean contact forces
    llt_model: list[float] = field(default_factory=list)
    roll: list[float] = field(default_factory=list)
    roll_est: list[float] = field(default_factory=list)
    curvature: list[float] = field(default_factory=list)
    status: list[int] = field(default_factory=list)
    #: the step inputs as sent (kept on request, for replay checks)
    inputs: list[dict[str, float]] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items() if k != "inputs"}


def load_library(precision: str = "double") -> Library:

    return host_library("rover", precision)


def _scalar(v: np.ndarray) -> float:
    return float(np.ravel(v)[0])


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


@dataclass
class _Sensed:
    """What a tick sees: the truth (for the log), and the path coordinates from the noisy GPS."""

    truth: Any
    s: float
    y: float
    psi_r: float
    s_true: float
    y_true: float


class _Loop(Plant[_Sensed, dict]):
    """One run's plant: the rover in its world under the generated controller, logged per tick."""

    def __init__(
        self,
        world: World,
        rover: Rover,
        ctrl: Any,
        scn: Scenario,
        p: RoverParams,
        rng: np.random.Generator,
        switches: tuple[float, float],
        keep_inputs: bool,
        sub: int,
    ) -> None:
        self.world, self.rover, self.ctrl, self.scn, self.p, self.rng = world, rover, ctrl, scn, p, rng
        self.sliding, self.limiter = switches
        self.keep_inputs, self.sub = keep_inputs, sub
        self.log_ = Log()
        self.lift_steps, self.rolled, self.max_llt = 0, False, 0.0
        self.finished: float | None = None
        self.s_hint, self.s_true = 0.0, 0.0
        self.normal_sum = np.zeros(4)

    def settle(self) -> None:
        self.rover.pre_step()
        self.world.step()

    def substep(self) -> None:
        self.rover.pre_step()
        self.world.step()
        self.normal_sum += self.rover.normal

    def sense(self, t: float) -> _Sensed:
        path, truth = self.scn.path, self.rover.truth()
        gps = truth.rear + self.rng.normal(0.0, GPS_NOISE_M, 2)
        s, y, psi_r = path.project(gps, self.s_hint)
        self.s_hint = s
        self.s_true, y_true, _ = path.project(truth.rear, self.s_true)
        return _Sensed(truth, s, y, psi_r, self.s_true, y_true)

    def act(self, t: float, sensed: _Sensed) -> dict:
        scn, p, path, rover, truth, s = self.scn, self.p, self.scn.path, self.rover, sensed.truth, sensed.s
        v_meas = rover.wheel_speed
        ahead = max(v_meas, 0.0) * p.steer_lookahead
        step_in = {
            "y": sensed.y,
            "theta": _wrap(truth.yaw + self.rng.normal(0.0, HEADING_NOISE_RAD) - sensed.psi_r),
            "c": path.curvature(s),
            "c_ahead": path.curvature(s + ahead),
            "c_preview": path.sharpest(s, p.preview_m(v_meas)),
            "v": v_meas,
            "omega": truth.yaw_rate + self.rng.normal(0.0, GYRO_NOISE),
            "delta": rover.delta,
            # a speed profile is read a metre ahead (it starts at rest; the drive lags)
            "v_des": (scn.v_des if scn.v_profile is None else float(scn.v_profile[path.index(s + 1.0)]))
            if s < path.length - 3.0
            else 0.0,
            "llt_limit": scn.llt_limit,
            "sliding": self.sliding,
            "limiter": self.limiter,
        }
        status, out = self.ctrl.step(**step_in)
        if self.keep_inputs:
            self.log_.inputs.append(step_in)
        rover.command(_scalar(out["delta_cmd"]), _scalar(out["v_cmd"]))
        self.normal_sum = np.zeros(4)
        return {"status": status, "out": out}

    def log(self, t: float, sensed: _Sensed, cmd: dict) -> None:
        # the contact forces averaged over the period (a load cell's reading: single physics
        # steps carry the contact solver's impulses, which chatter on a height field)
        n = self.normal_sum / self.sub
        tick_llt = contact_llt(n)
        if np.any(n < LIFT_N):
            self.lift_steps += self.sub
        self.max_llt = max(self.max_llt, abs(tick_llt))
        self.chassis_roll = self.rover.chassis_roll()
        log, truth, out = self.log_, sensed.truth, cmd["out"]
        log.t.append(t)
        log.s.append(sensed.s_true)
        log.lat_err.append(sensed.y_true)
        log.surface.append(truth.surface)
        log.speed.append(truth.speed)
        log.v_cmd.append(_scalar(out["v_cmd"]))
        log.v_max.append(_scalar(out["v_max"]))
        log.delta_cmd.append(_scalar(out["delta_cmd"]))
        log.delta.append(truth.delta)
        log.alpha_true.append(truth.alpha)
        log.alpha_est.append(np.asarray(out["alpha"], dtype=float).ravel())
        log.c_est.append(np.asarray(out["C"], dtype=float).ravel())
        log.llt_contact.append(tick_llt)
        log.llt_model.append(_scalar(out["llt"]))
        log.roll.append(truth.roll)
        log.roll_est.append(_scalar(out["phi"]))
        log.curvature.append(self.scn.path.curvature(sensed.s_true))
        log.status.append(int(cmd["status"]))

    def stop(self, t: float, sensed: _Sensed) -> bool:
        if abs(self.chassis_roll) > ROLLOVER_RAD:
            self.rolled = True
            return True
        length = self.scn.path.length
        if sensed.s_true >= length - 0.5 or (sensed.s_true >= length - 3.0 and sensed.truth.speed < 0.05):
            self.finished = t
            return True
        return False

    def progress(self, t: float, sensed: _Sensed) -> float:
        return sensed.s_true / self.scn.path.length


def run(
    scn: Scenario,
    variant: str,
    lib: Library,
    seed: int = 1,
    max_time: float | None = None,
    progress: Callable[[str], None] | None = None,
    keep_inputs: bool = False,
) -> tuple[dict, Log]:
    """Drive ``scn`` with one controller variant; returns the metrics and the per-tick log."""
    if variant not in VARIANTS:
        raise UnknownNameError(f"unknown variant '{variant}' (known: {', '.join(VARIANTS)})")
    sliding, limiter = VARIANTS[variant]
    p, sp = load_params(), load_sim_params()
    rng = np.random.default_rng(seed)
    dt = 1.0 / PHYSICS_HZ
    sub = round(p.Ts * PHYSICS_HZ)
    ctrl = lib.controllers["ctrl"]
    ctrl.reset()
    path = scn.path
    limit = max_time if max_time is not None else 2.0 * path.length / max(scn.v_des * 0.5, 0.5) + 10.0
    with World(scn.terrain, dt) as world:
        x0, y0 = path.xy[0]
        z0 = 0.0
        if scn.grid is not None:
            scn.grid.add_to(world.client)
            z0 = float(scn.grid.height(x0, y0))
        rover = Rover(world.client, p, sp, scn.ground, (float(x0), float(y0), float(path.psi[0])), dt, z0)
        loop = _Loop(world, rover, ctrl, scn, p, rng, (sliding, limiter), keep_inputs, sub)
        drive(
            loop,
            settle_steps=int(0.5 * PHYSICS_HZ),  # settle on the springs
            ticks=int(limit / p.Ts),
            substeps=sub,
            tick_time=lambda tick: tick * p.Ts,
            progress=progress,
            label=f"{scn.name}/{variant}",
            of="the path",
        )
    log = loop.log_
    return score(log, scn, p, loop.finished, loop.rolled, loop.lift_steps * dt, loop.max_llt), log


def score(
    log: Log, scn: Scenario, p: RoverParams, finished: float | None, rolled: bool, lift_s: float, max_llt: float
) -> dict:
    """The metrics of one run (errors after ``skip_m`` metres of path)."""
    a = log.arrays()
    after = a["s"] >= scn.skip_m
    err = np.abs(a["lat_err"])
    rms = {}
    for ground in ("asphalt", "grass"):
        mask = after & (a["surface"] == ground)
        rms[ground] = float(np.sqrt(np.mean(a["lat_err"][mask] ** 2))) if mask.any() else None
    # sideslip estimate against the truth in curves; "steady": at least STEADY_M into a curve
    curving = after & (np.abs(a["curvature"]) > 1e-6)
    since = scn.path.since_change()[[scn.path.index(v) for v in a["s"]]]
    steady = curving & (since >= STEADY_M)
    err_all = np.abs(a["alpha_est"] - a["alpha_true"])
    alpha_err = err_all[curving] if curving.any() else np.zeros((0, 2))
    alpha_steady = err_all[steady] if steady.any() else np.zeros((0, 2))
    # the stiffness estimates where they have converged: the last steady-curve tick on each ground
    c_final = {}
    for ground in ("asphalt", "grass"):
        idx = np.nonzero(steady & (a["surface"] == ground))[0]
        c_final[ground] = a["c_est"][idx[-1]].tolist() if idx.size else None
    return {
        "crossed": bool(finished is not None and not rolled),
        "rollover": bool(rolled),
        "time_s": float(finished if finished is not None else a["t"][-1]),
        "path_m": scn.path.length,
        "progress_m": float(a["s"][-1]),
        "v_des": scn.v_des,
        "llt_limit": scn.llt_limit,
        "max_abs_lat_err_m": float(np.max(err[after])) if after.any() else None,
        "rms_lat_err_m": rms,
        "max_abs_llt": float(max_llt),
        "wheel_liftoff_s": float(lift_s),
        "cf_est": {g: (v[0] if v else None) for g, v in c_final.items()},
        "cr_est": {g: (v[1] if v else None) for g, v in c_final.items()},
        "alpha_err_deg_median": float(np.degrees(np.median(alpha_err))) if alpha_err.size else None,
        "alpha_err_deg_p95": float(np.degrees(np.percentile(alpha_err, 95))) if alpha_err.size else None,
        "alpha_err_deg_steady_p95": float(np.degrees(np.percentile(alpha_steady, 95))) if alpha_steady.size else None,
        "alpha_err_deg_steady_max": float(np.degrees(np.max(alpha_steady))) if alpha_steady.size else None,
        "max_speed": float(np.max(a["speed"])),
        "status_nonzero_ticks": int(np.count_nonzero(a["status"])),
        "ticks": len(a["t"]),
    }
