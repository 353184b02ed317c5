"""Run six-track scenarios for several controllers (in parallel) and write their outputs.

Each run writes ``out/sixtrack-<scenario>/<controller>/`` with ``metrics.json``,
``log.npz``, ``errors.png`` (error norms per flipper pair and CoM over time),
``trajectory.png`` (top view), ``motion.png`` (speed, yaw rate, slip norm) and
``snapshots.png`` (rendered frames). A run is written to a temporary folder and
moved into place when complete, so an interrupted campaign leaves no
half-written run behind.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import numpy as np

from base import paths
from base.errors import UnknownNameError
from sim.campaign import Campaign, atomic_dir, merge_summary
from sim.campaign import say as _say
from sim.sixtrack import plots
from sim.sixtrack.run import CONTROLLERS, load_library, plan_for, run, save
from sim.sixtrack.run import scenario as get_scenario

PREFIX = "sixtrack-"


def run_one(scenario: str, controller: str, out_root: Path, snapshots: bool = True) -> dict:
    """One run, written atomically to ``out_root/sixtrack-<scenario>/<controller>/``."""

    scn = get_scenario(scenario)
    lib = load_library() if controller.startswith("unified") else None
    with atomic_dir(out_root / f"{PREFIX}{scenario}" / controller) as tmp:
        t0 = time.perf_counter()
        plan = plan_for(scn)
        metrics, log = run(scn, controller, lib, progress=_say, snapshot_dir=tmp if snapshots else None, plan=plan)
        metrics["wall_s"] = round(time.perf_counter() - t0, 2)
        save(tmp, metrics, log)
        title = f"sixtrack-{scenario}, {controller}"
        plots.error_norms(log, title, tmp / "errors.png")
        plots.trajectory(log, plan, title, tmp / "trajectory.png")
        plots.motion(log, title, tmp / "motion.png")
        if snapshots:
            shots = metrics.get("snapshots", [])
            labels = [f"t = {f['t_s']:.1f} s, {f['s_m']:.1f} m along" for f in shots]
            plots.snapshot_strip([tmp / f["file"] for f in shots], tmp / "snapshots.png", labels)
    verdict = "crossed" if metrics["crossed"] else ("TIPPED" if metrics["tipped"] else "did not cross")
    _say(
        f"{scenario}/{controller}: {verdict} in {metrics['time_s']:.1f} s, mean flipper error "
        f"{metrics['mean_flipper_err_m']:.3f} m, mean CoM error {metrics['mean_com_err_m']:.3f} m "
        f"({metrics['wall_s']:.0f} s wall)"
    )
    return metrics


def route_length(waypoints: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1)))


def campaign(
    scenarios: list[str], controllers: list[str], snapshots: bool = True, out_root: Path | None = None
) -> Campaign:
    """All (scenario, controller) pairs, checked and with the library built, ready for :func:`run_campaigns`;
    its result is the metrics by scenario and controller."""

    for s in scenarios:
        get_scenario(s)  # unknown names fail before any work starts
    for c in controllers:
        if c not in CONTROLLERS:
            raise UnknownNameError(f"unknown controller '{c}' (known: {', '.join(CONTROLLERS)})")
    if any(c.startswith("unified") for c in controllers):
        load_library()  # build once, before the workers start
    root = out_root or paths.out_dir()
    length = {s: route_length(get_scenario(s).waypoints) for s in scenarios}  # a run's length goes with it

    def finish(results: dict[str, dict[str, dict]]) -> dict[str, dict[str, dict]]:
        for s in scenarios:
            merge_summary(root / f"{PREFIX}{s}", results.get(s, {}))
        return {s: results.get(s, {}) for s in scenarios}

    return Campaign(
        "sixtrack",
        partial(run_one, out_root=root, snapshots=snapshots),
        [(s, c) for s in scenarios for c in controllers],
        cost=lambda s, _c: length[s],
        finish=finish,
    )
