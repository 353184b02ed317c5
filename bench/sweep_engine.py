"""The sweep engine's own cost: rows that do nothing (:func:`sim.sweep_run.noop`) run serially and on
local Dask clusters of 1 and 2 workers, in the same run. Runs per minute and the time per row beyond
the serial one: what distributing a row costs, before any physics."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from base import paths
from sim.sweep import Param, Sweep
from sim.sweep_run import run_sweep

ROWS = 200


def _noop(rows: int) -> Sweep:
    return Sweep("engine-noop", "noop", "noop", 1, rows, ("value",), (Param("sleep_s", (0.0,)),))


def measure(rows: int = ROWS, workers: tuple[int, ...] = (0, 1, 2)) -> dict:
    """Per worker count: wall time (the cluster's start included), runs per minute, ms per row."""
    out: dict = {"rows": rows, "runs": {}}
    for n in workers:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            outcome = run_sweep(_noop(rows), Path(tmp), workers=n, progress=lambda s: None)
            wall = time.perf_counter() - t0
        assert outcome.ran == rows and outcome.failed == 0
        label = "serial" if n == 0 else f"{n} worker{'s' if n > 1 else ''}"
        out["runs"][label] = {
            "wall_s": round(wall, 3),
            "rows_wall_s": outcome.wall_s,  # the rows alone, the cluster's start aside
            "runs_per_min": round(60.0 * rows / outcome.wall_s, 1),
            "ms_per_row": round(1e3 * outcome.wall_s / rows, 3),
        }
    # the last run of each sweep found in out/sweeps/ (its rows' wall time, as roughgen sweep measured it)
    kept = sorted((paths.out_dir() / "sweeps").glob("*/summary.json"))
    out["sweeps"] = {f.parent.name: {k: json.loads(f.read_text())[k] for k in ("total", "ran", "wall_s")} for f in kept}
    serial = out["runs"].get("serial")
    for label, r in out["runs"].items():
        if serial and label != "serial":
            r["overhead_ms_per_row"] = round(r["ms_per_row"] - serial["ms_per_row"], 3)
    return out


def markdown(bench: dict) -> list[str]:
    """The report's table of the engine's cost (from ``out/bench.json``)."""
    eng = bench.get("sweep_engine")
    if not eng:
        return []
    lines = [
        f"### Sweep engine: {eng['rows']} rows that do nothing (`roughgen sweep`'s own cost per row)",
        "",
        "| on | wall s (with the cluster's start) | rows alone s | runs per minute | ms per row | beyond serial ms |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in eng["runs"].items():
        extra = r.get("overhead_ms_per_row", "-")
        lines.append(
            f"| {label} | {r['wall_s']} | {r['rows_wall_s']} | {r['runs_per_min']} | {r['ms_per_row']} | {extra} |"
        )
    lines.append("")
    if eng.get("sweeps"):
        lines += ["| sweep | rows | run last time | wall s |", "|---|---|---|---|"]
        lines += [f"| {n} | {w['total']} | {w['ran']} | {w['wall_s']} |" for n, w in eng["sweeps"].items()]
        lines.append("")
    return lines
