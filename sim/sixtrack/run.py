"""Run a six-track scenario in closed loop and score it.

The loop: every physics step the suspension and belt forces are applied; every
``1 / RATE_HZ`` s the sensors are read, the controller computes belt speeds and
flipper rates, and they are applied until the next tick. Scores are measured
against the plan in space, the same way for every controller: at each tick the
CoM is projected onto the planned route (monotonically, so a lap cannot jump),
and the CoM and end-point errors are the distances to the planned CoM and end
points at that route position.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from base.errors import UnknownNameError
from models.sixtrack.params import SixTrackParams, load_params
from runtime.host import host_library
from runtime.loader import Library
from sim.loop import Plant, drive
from sim.sixtrack.controllers import Command, Decoupled, Manual, Unified
from sim.sixtrack.planner import Plan
from sim.sixtrack.robot import Actuation, SixTrackSim, State
from sim.sixtrack.scenarios import SCENARIOS, Scenario
from sim.sixtrack.tuned import BASELINES, chosen_lookahead, chosen_speeds
from sim.world import World

RATE_HZ = 50
PHYSICS_HZ = 250
SETTLE_S = 1.0
SLIP_WINDOW_S = 1.0
CONVERGED_M = 0.05  # error norm under which a run counts as converged
SETTLED_M = 0.02  # flipper error bound on flat ground: the flat-part figures count once a run has settled within it
BLOWUP_SPEED = 5.0  # [m/s] a CoM faster than this means the simulation diverged
#: [m] a 1 s window whose flipper scrub norm stays under this is one in which the flippers are still
STILL_SCRUB_M = 0.01
CONTROLLERS = ("unified", "unified-noslip", "decoupled", "manual")
MANUAL_DELAY_S = 0.8


def baseline_speed(controller: str, speed: float | None = None) -> float | None:
    """A baseline's cruise speed: ``speed`` if given, else the one `roughgen sim sixtrack-tune` chose
    (read from ``sim/sixtrack/tune.json`` when needed, so the tune itself runs without one);
    ``None`` for the unified controllers."""
    if controller not in BASELINES:
        return None
    return speed if speed is not None else chosen_speeds()[controller]


def tracker_lookahead(controller: str, lookahead: float | None = None) -> float | None:
    """The decoupled tracker's pure-pursuit look-ahead: ``lookahead`` if given, else the tune's choice;
    ``None`` for the other controllers."""
    if controller != "decoupled":
        return None
    return lookahead if lookahead is not None else chosen_lookahead()


@dataclass
class Log:
    """Per-tick arrays of one run."""

    t: np.ndarray
    pos: np.ndarray
    rpy: np.ndarray
    vel: np.ndarray
    omega_z: np.ndarray
    theta: np.ndarray
    cmd: np.ndarray  # (n, 8): vr, vl, six flipper rates
    ends: np.ndarray  # (n, 6, 3)
    ends_des: np.ndarray  # (n, 6, 3) at the projected route position (interpolated between samples)
    com_des: np.ndarray  # (n, 3)
    slip: np.ndarray  # (n, 6, 2) belt slip speeds, along and across each belt [m/s]
    scrub: np.ndarray  # (n, 6) the part of the slip along each belt from its flipper's rotation [m/s]
    load: np.ndarray  # (n, 6) normal force of the ground on each track [N]
    status: np.ndarray
    compute_s: np.ndarray
    s_route: np.ndarray
    route_idx: np.ndarray
    inputs: list[dict[str, np.ndarray | float]]  # controller inputs (unified only), for replay checks


def make_controller(
    name: str,
    p: SixTrackParams,
    plan: Plan,
    lib: Library | None,
    speed: float | None = None,
    lookahead: float | None = None,
) -> Unified | Decoupled | Manual:
    """The named controller; ``speed`` caps the unified controller's pace and is a baseline's cruise
    speed (default: the tuned one); ``lookahead`` overrides the decoupled tracker's tuned look-ahead (for
    tuning)."""
    if name in ("unified", "unified-noslip"):
        if lib is None:
            raise ValueError(f"controller '{name}' needs the compiled library")
        return Unified(lib, plan, 1.0 / RATE_HZ, slip_gain=1.0 if name == "unified" else 0.0, cap=speed)
    if name not in BASELINES:
        raise UnknownNameError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)})")
    cruise = baseline_speed(name, speed)
    assert cruise is not None  # a baseline always has one: the given speed, or the tune's
    if name == "manual":
        return Manual(p, plan, cruise, MANUAL_DELAY_S)
    reach = tracker_lookahead(name, lookahead)
    assert reach is not None  # likewise for the decoupled tracker's look-ahead
    return Decoupled(p, plan, cruise, reach)


def load_library(precision: str = "double") -> Library:
    """The generated controller, built for the host if the build is missing or stale."""

    return host_library("sixtrack", precision)


def plan_for(scn: Scenario, p: SixTrackParams | None = None) -> Plan:
    """The plan of a scenario: its height map, route and plan settings, for the machine ``p`` (the
    model's own if not given; the plan carries it to the simulated machine and the controllers)."""
    return Plan(p or load_params(), scn.terrain.height_map(), scn.waypoints, scn.plan)


class _Loop(Plant[State, Command]):
    """One run's plant: the robot in its world under ``ctrl``, logged per tick against ``plan``."""

    def __init__(
        self,
        world: World,
        robot: SixTrackSim,
        ctrl: Any,
        plan: Plan,
        dt: float,
        keep_inputs: bool,
        snapshot_dir: Path | None,
    ) -> None:
        self.world, self.robot, self.ctrl, self.plan, self.dt = world, robot, ctrl, plan, dt
        self.keep_inputs, self.snapshot_dir = keep_inputs, snapshot_dir
        self.snap_at = snapshot_points(plan) if snapshot_dir is not None else []  # route positions to render
        self.snaps: list[dict] = []
        self.rows: dict[str, list] = {k: [] for k in Log.__dataclass_fields__ if k != "inputs"}
        self.inputs: list[dict[str, np.ndarray | float]] = []
        self.s_idx, self.tipped, self.blowup = 0, False, False
        self.finished_at: float | None = None
        self.compute = 0.0
        self.window = int(len(plan.s) * 0.02)

    def substep(self) -> None:
        self.robot.pre_step(self.dt)
        self.world.step()

    def sense(self, t: float) -> State:
        return self.robot.state(t)

    def act(self, t: float, st: State) -> Command:
        # CPU time of the controller call (the loader's packing included): what the controller
        # costs; the host descheduling the simulation is not the controller missing its period
        t0 = time.thread_time()
        cmd = self.ctrl.step(st)
        self.compute = time.thread_time() - t0
        if self.keep_inputs and isinstance(self.ctrl, Unified):
            self.inputs.append(self.ctrl.last_inputs)
        self.robot.command(cmd.vr, cmd.vl, cmd.flipper_rates)
        return cmd

    def record(self, t: float, st: State, cmd: Command) -> None:
        plan, rows = self.plan, self.rows
        # monotone projection of the CoM on the route
        lo, hi = max(0, self.s_idx - self.window // 4), min(len(plan.s), self.s_idx + self.window + 1)
        self.s_idx = lo + int(np.argmin(np.sum((plan.xy[lo:hi] - st.pos[None, :2]) ** 2, axis=1)))
        rows["t"].append(t)
        rows["pos"].append(st.pos)
        rows["rpy"].append(st.rpy)
        rows["vel"].append(st.vel)
        rows["omega_z"].append(st.omega_body[2])
        rows["theta"].append(st.theta)
        rows["cmd"].append(np.concatenate([[cmd.vr, cmd.vl], cmd.flipper_rates]))
        rows["ends"].append(st.ends)
        # scored at the CoM's foot between samples: the nearest sample alone would add up to half
        # a sample spacing of error along the route to every end point
        k, a = plan.foot(self.s_idx, st.pos)
        rows["ends_des"].append((1 - a) * plan.ends[k] + a * plan.ends[k + 1])
        rows["com_des"].append((1 - a) * plan.com[k] + a * plan.com[k + 1])
        rows["slip"].append(st.slip)
        rows["scrub"].append(st.scrub)
        rows["load"].append(st.load)
        rows["status"].append(cmd.status)
        rows["compute_s"].append(self.compute)
        rows["s_route"].append(plan.s[k] + a * (plan.s[k + 1] - plan.s[k]))
        rows["route_idx"].append(self.s_idx)
        if self.snapshot_dir is not None and self.snap_at and plan.s[self.s_idx] >= self.snap_at[0]:
            self.snap_at.pop(0)
            path = self.snapshot_dir / f"snap_{len(self.snaps):02d}.png"
            self.world.snapshot(st.pos, math.degrees(st.rpy[2]) - 60.0, path)
            self.snaps.append({"file": path.name, "t_s": round(t, 2), "s_m": round(float(rows["s_route"][-1]), 2)})

    def stop(self, t: float, st: State) -> bool:
        if self.robot.tipped(st):
            self.tipped = True
            return True
        if not (np.all(np.isfinite(st.pos)) and float(np.linalg.norm(st.vel)) < BLOWUP_SPEED):
            self.blowup = self.tipped = True  # the physics diverged: the run is lost, and says so
            return True
        end_dist = float(np.linalg.norm(st.pos[:2] - self.plan.xy[-1]))
        if self.plan.s[self.s_idx] >= self.plan.length - 0.5 and end_dist < 0.6:
            self.finished_at = t
            return True
        return False

    def progress(self, t: float, st: State) -> float:
        return float(self.plan.s[self.s_idx] / self.plan.length)


def run(
    scn: Scenario,
    controller: str,
    lib: Library | None = None,
    max_time: float | None = None,
    progress: Callable[[str], None] | None = None,
    snapshot_dir: Path | None = None,
    keep_inputs: bool = False,
    speed: float | None = None,
    plan: Plan | None = None,
    lookahead: float | None = None,
    grip: float | None = None,
) -> tuple[dict, Log]:
    """Drive ``scn`` with ``controller`` (``plan``: :func:`plan_for` ``(scn)`` if not given; ``grip``: the
    belts' friction along themselves, if not the simulated machine's own)."""
    plan = plan or plan_for(scn)
    p = plan.p
    dt = 1.0 / PHYSICS_HZ
    sub = PHYSICS_HZ // RATE_HZ
    # time allowed: the plan's duration, or the route at the given (or a baseline's own) speed, plus a
    # margin
    speed = speed if speed is not None else baseline_speed(controller)
    own = plan.length / speed if speed else plan.duration
    limit = 1.2 * max(plan.duration, own) + scn.timeout_extra_s if max_time is None else max_time
    with World(scn.terrain, dt) as world:
        x0, y0, yaw0 = scn.start
        z0 = float(scn.terrain.height(np.array(x0), np.array(y0))) + plan.height + 0.03
        act = None if grip is None else dataclasses.replace(Actuation.for_model(p), mu_long=grip)
        robot = SixTrackSim(world.client, p, (x0, y0, z0), yaw0, plan.theta, act=act)
        ctrl = make_controller(controller, p, plan, lib, speed, lookahead)
        loop = _Loop(world, robot, ctrl, plan, dt, keep_inputs, snapshot_dir)
        drive(
            loop,
            settle_steps=int(SETTLE_S * PHYSICS_HZ),
            ticks=int(limit * RATE_HZ),
            substeps=sub,
            tick_time=lambda tick: tick / RATE_HZ,
            progress=progress,
            label=f"{scn.name}/{controller}",
        )
    log = Log(**{k: np.asarray(v) for k, v in loop.rows.items()}, inputs=loop.inputs)
    metrics = score(log, plan, loop.finished_at, loop.tipped)
    metrics["physics_blowup"] = loop.blowup
    if snapshot_dir is not None:
        metrics["snapshots"] = loop.snaps
    if speed is not None:
        metrics["speed_mps"] = speed
    if isinstance(ctrl, Decoupled):
        metrics["lookahead_m"] = ctrl.lookahead
    return metrics, log


def _window_sum(x: np.ndarray, n: int) -> np.ndarray:
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    return c[n:] - c[:-n] if len(x) >= n else c[-1:] - c[:1]


def window_norm(speed: np.ndarray) -> np.ndarray:
    """Per 1 s window, the RMS over the tracks of the distance moved at ``speed`` (n, 6) [m]."""
    dist = _window_sum(np.abs(speed) / RATE_HZ, int(SLIP_WINDOW_S * RATE_HZ))
    return np.sqrt(np.mean(dist**2, axis=1))


def slip_norms(slip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slip norm (along the belts: the slip the ratio rho describes) and skid norm (across them: the
    sideways slide every skid-steered turn needs), per 1 s window: the RMS over the six tracks of
    the distance slipped in the window [m]."""
    return window_norm(slip[:, :, 0]), window_norm(slip[:, :, 1])


def worst_slip_window(t: np.ndarray, slip_norm: np.ndarray, scrub_norm: np.ndarray) -> dict[str, float]:
    """The window of the max of ``slip_norm`` (from :func:`slip_norms`; ``t`` the ticks' times):
    when it ends, its slip norm, and in it ``scrub_norm``, the same norm of the flipper scrub alone
    (:func:`window_norm` of the contacts' motion along the belts from the flippers' own rotation,
    which no belt speed takes out, since the three tracks of a side share one belt) [m]."""
    k = int(np.argmax(slip_norm))
    end = min(len(t) - 1, k + int(SLIP_WINDOW_S * RATE_HZ) - 1)
    return {"t_end_s": float(t[end]), "slip_norm_m": float(slip_norm[k]), "scrub_norm_m": float(scrub_norm[k])}


def still_slip_norm(slip_norm: np.ndarray, scrub_norm: np.ndarray) -> float | None:
    """The max of ``slip_norm`` over the 1 s windows in which the flippers are still (``scrub_norm``,
    the same windows' scrub norm, under :data:`STILL_SCRUB_M`): the belts' own slip, the part that
    slip compensation, which sets the belt speeds, can act on [m]; ``None`` if the flippers scrub in
    every window."""
    still = scrub_norm < STILL_SCRUB_M
    return float(np.max(slip_norm[still])) if still.any() else None


def load_share(load: np.ndarray) -> dict[str, float]:
    """Share of the ground's normal force carried by each pair of tracks (front, middle, rear), the
    mean over the ticks on which any track touches: which tracks the machine stands and turns on."""
    total = np.sum(load, axis=1)
    on = total > 0.0
    if not on.any():
        return {"front": 0.0, "middle": 0.0, "rear": 0.0}
    pair = np.add.reduceat(load[on], [0, 2, 4], axis=1) / total[on, None]
    return dict(zip(("front", "middle", "rear"), (float(x) for x in np.mean(pair, axis=0)), strict=True))


def _first_second_under(below: np.ndarray) -> int | None:
    """The first tick from which ``below`` holds for a whole second, or ``None``."""
    n = int(RATE_HZ)
    held = np.convolve(below.astype(int), np.ones(n, dtype=int), mode="valid") == n
    return int(np.argmax(held)) if held.any() else None


def planar_velocity(log: Log) -> tuple[np.ndarray, np.ndarray]:
    """The CoM's horizontal velocity in the heading frame: forward and sideways (to the left) [m/s]."""
    c, s = np.cos(log.rpy[:, 2]), np.sin(log.rpy[:, 2])
    return log.vel[:, 0] * c + log.vel[:, 1] * s, -log.vel[:, 0] * s + log.vel[:, 1] * c


def icr_ahead(log: Log, min_ticks: int = 50) -> float | None:
    """How far ahead of the CoM the machine turned about [m]: the least squares fit of the body's
    sideways speed to ``-x * yaw rate`` over the level, moving, turning ticks (the plan assumes
    ``PlanConfig.icr_ahead``); ``None`` with fewer than ``min_ticks`` such ticks."""
    vx, vy = planar_velocity(log)
    w = log.omega_z
    use = np.all(np.abs(log.rpy[:, :2]) < 0.03, axis=1) & (np.abs(w) > 0.03) & (vx > 0.1)
    if int(np.sum(use)) < min_ticks:
        return None
    return float(-np.sum(vy[use] * w[use]) / np.sum(w[use] ** 2))


def snapshot_points(plan: Plan, frames: int = 6) -> list[float]:
    """Route positions [m] at which to render the machine: shortly after the start, then
    ``frames - 1`` along the stretches of the route that are not flat ground (where the obstacles
    are), shared among them by length (at least one each, spread evenly inside each; with more
    stretches than that, every stretch's middle, thinned out evenly). A route with nothing but flat
    ground gets its frames spread evenly along it."""
    rough = ~np.asarray(plan.flat, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rough.astype(np.int8), [0]])))
    spans = [(float(plan.s[a]), float(plan.s[b - 1])) for a, b in zip(edges[0::2], edges[1::2], strict=True)]
    if not spans:
        return [float(x) for x in plan.length * (np.arange(frames) + 0.5) / frames]
    share = (frames - 1) * np.array([s1 - s0 for s0, s1 in spans]) / max(sum(s1 - s0 for s0, s1 in spans), 1e-9)
    count = np.maximum(1, np.floor(share)).astype(int)
    for k in np.argsort(count - share):  # largest remainders first
        if count.sum() >= frames - 1:
            break
        count[k] += 1
    points = [s0 + (s1 - s0) * (j + 0.5) / n for (s0, s1), n in zip(spans, count, strict=True) for j in range(n)]
    if len(points) > frames - 1:
        points = [points[int(k)] for k in np.round(np.linspace(0, len(points) - 1, frames - 1))]
    return sorted([0.03 * plan.length, *(float(x) for x in points)])  # an obstacle may come first


def score(log: Log, plan: Plan, finished_at: float | None, tipped: bool) -> dict:
    """The metrics of one run (see the module docstring for how errors are measured)."""
    e_leg = np.linalg.norm(log.ends - log.ends_des, axis=2)  # (n, 6)
    e_com = np.linalg.norm(log.pos - log.com_des, axis=1)
    dt = 1.0 / RATE_HZ
    slip_norm, skid_norm = slip_norms(log.slip)
    scrub_norm = window_norm(log.scrub)  # the same windows as slip_norm's
    fwd, _ = planar_velocity(log)
    k = max(1, int(0.2 * RATE_HZ))  # 0.2 s moving average: speeds, not contact impulses
    smooth = np.ones(k) / k
    v_s = np.convolve(fwd, smooth, mode="valid")
    w_s = np.convolve(log.omega_z, smooth, mode="valid")
    compute = log.compute_s
    # convergence: the first tick from which every error norm stays under CONVERGED_M for a second;
    # settling: the same for the flipper errors under SETTLED_M, the bound they are held to on flat
    # ground, so that the flat-part figures describe tracking, not the tail of the initial approach
    conv = _first_second_under((np.max(e_leg, axis=1) < CONVERGED_M) & (e_com < CONVERGED_M))
    settled = _first_second_under(np.max(e_leg, axis=1) < SETTLED_M)
    flat = plan.flat[log.route_idx] & (np.arange(len(log.t)) >= (settled if settled is not None else len(log.t)))
    e_flat = e_leg[flat]
    return {
        "crossed": bool(finished_at is not None and not tipped),
        "tipped": bool(tipped),
        "time_s": float(finished_at if finished_at is not None else log.t[-1]),
        "plan_time_s": float(plan.duration),
        "route_m": float(plan.length),
        "progress_m": float(log.s_route[-1]),
        "mean_flipper_err_m": float(np.mean(e_leg)),
        "max_flipper_err_m": {
            "front": float(np.max(e_leg[:, 0:2])),
            "middle": float(np.max(e_leg[:, 2:4])),
            "rear": float(np.max(e_leg[:, 4:6])),
        },
        "mean_com_err_m": float(np.mean(e_com)),
        "max_com_err_m": float(np.max(e_com)),
        "max_slip_norm_m": float(np.max(slip_norm)),
        "worst_slip_window": worst_slip_window(log.t, slip_norm, scrub_norm),
        "max_slip_norm_still_m": still_slip_norm(slip_norm, scrub_norm),
        "load_share": load_share(log.load),
        "max_skid_norm_m": float(np.max(skid_norm)),
        "converged_s": None if conv is None else float(log.t[conv]),
        "settled_s": None if settled is None else float(log.t[settled]),
        "flat_flipper_err_mean_m": float(np.mean(e_flat)) if e_flat.size else None,
        "flat_flipper_err_max_m": float(np.max(e_flat)) if e_flat.size else None,
        "flat_share": float(np.mean(plan.flat[log.route_idx])),
        "icr_ahead_m": icr_ahead(log),
        "plan_icr_ahead_m": float(plan.cfg.icr_ahead),
        "v_max": float(np.max(np.abs(v_s))),
        "w_max": float(np.max(np.abs(w_s))),
        "max_roll_deg": float(np.degrees(np.max(np.abs(log.rpy[:, 0])))),
        "max_pitch_deg": float(np.degrees(np.max(np.abs(log.rpy[:, 1])))),
        "ticks": len(log.t),
        "rate_hz": RATE_HZ,
        "deadline_misses": int(np.sum(compute > dt)),
        "compute_us_median": float(np.median(compute) * 1e6),
        "status_counts": {str(int(s)): int(np.sum(log.status == s)) for s in np.unique(log.status)},
    }


def scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise UnknownNameError(f"unknown six-track scenario '{name}' (known: {', '.join(SCENARIOS)})")
    return SCENARIOS[name]


def save(out_dir: Path, metrics: dict, log: Log) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    np.savez_compressed(out_dir / "log.npz", **{k: getattr(log, k) for k in Log.__dataclass_fields__ if k != "inputs"})


__all__ = ["CONTROLLERS", "RATE_HZ", "run", "save", "scenario", "score"]
