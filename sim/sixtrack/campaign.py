"""Run six-track scenarios for several controllers (in parallel) and write their outputs.

Each run writes ``out/sixtrack-<scenario>/<controller>/`` with ``metrics.json``,
``log.npz``, ``errors.png`` (error norms per flipper pair and CoM over time),
``trajectory.png`` (top view), ``motion.png`` (speed, yaw rate, slip norm) and
``snapshots.png`` (rendered frames). A run is written to a temporary folder and
moved into place when complete, so an interrupted campaign leaves no
half-written run behind.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from codegen import paths

PREFIX = "sixtrack-"


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_one(scenario: str, controller: str, out_root: Path, snapshots: bool = True) -> dict:
    """One run, written atomically to ``out_root/sixtrack-<scenario>/<controller>/``."""
    from sim.sixtrack import plots
    from sim.sixtrack.run import load_library, plan_for, run, save
    from sim.sixtrack.run import scenario as get_scenario

    scn = get_scenario(scenario)
    final = out_root / f"{PREFIX}{scenario}" / controller
    tmp = final.with_name(f".{controller}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    lib = load_library() if controller.startswith("unified") else None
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
        plots.snapshot_strip(sorted(tmp.glob("snap_*.png")), tmp / "snapshots.png")
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)
    verdict = "crossed" if metrics["crossed"] else ("TIPPED" if metrics["tipped"] else "did not cross")
    _say(
        f"{scenario}/{controller}: {verdict} in {metrics['time_s']:.1f} s, mean flipper error "
        f"{metrics['mean_flipper_err_m']:.3f} m, mean CoM error {metrics['mean_com_err_m']:.3f} m "
        f"({metrics['wall_s']:.0f} s wall)"
    )
    return metrics


def run_campaign(
    scenarios: list[str], controllers: list[str], jobs: int = 2, snapshots: bool = True, out_root: Path | None = None
) -> dict[str, dict[str, dict]]:
    """All (scenario, controller) pairs; returns metrics by scenario and controller."""
    from sim.sixtrack.run import CONTROLLERS, load_library
    from sim.sixtrack.run import scenario as get_scenario

    for s in scenarios:
        get_scenario(s)  # unknown names fail before any work starts
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"unknown controller '{c}' (known: {', '.join(CONTROLLERS)})")
    if any(c.startswith("unified") for c in controllers):
        load_library()  # build once, before the workers start
    root = out_root or paths.out_dir()
    pairs = [(s, c) for s in scenarios for c in controllers]
    results: dict[str, dict[str, dict]] = {s: {} for s in scenarios}
    _say(f"sixtrack: {len(pairs)} runs on {jobs} worker(s)")
    if jobs <= 1:
        for s, c in pairs:
            results[s][c] = run_one(s, c, root, snapshots)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(run_one, s, c, root, snapshots): (s, c) for s, c in pairs}
            for fut in as_completed(futures):
                s, c = futures[fut]
                results[s][c] = fut.result()
    for s in scenarios:
        folder = root / f"{PREFIX}{s}"
        summary = folder / "summary.json"
        merged = json.loads(summary.read_text()) if summary.is_file() else {}
        merged.update(results[s])
        summary.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    return results
