"""The biped's whole-body control tick timed natively on a logged walk (``roughgen bench``'s ``wbc_tick``).

A short walk in PyBullet under the generated controller records every tick's inputs; a C harness
(``bench/wbc_tick.c``, the host compiler and flags of the other harnesses) replays them in order,
warm starts included, timing each ``biped_wbc_step`` (QP assembly + solve + torques) and each
``biped_wbc_qp`` (assembly alone). Median and p99 are over all ticks of all passes.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from codegen import paths
from codegen.build import model_c_files, require, run
from codegen.targets import STRICT, host

HERE = Path(__file__).resolve().parent
WALK_S = {"quick": 2.5, "full": 4.5}
PASSES = {"quick": 2, "full": 5}


def record_inputs(t_max: float, dest: Path) -> int:
    """Simulate the walk for ``t_max`` s and write the ticks' inputs (doubles) to ``dest``."""
    from sim.biped.control import WBCController
    from sim.biped.run import Scenario
    from sim.biped.run import run as walk

    _, log = walk(Scenario("walk"), WBCController(), t_max=t_max)
    rows = [np.concatenate([d["q"], d["v"], d["ref"], d["tau_prev"]]) for d in log.inputs]
    np.asarray(rows, dtype=np.float64).tofile(dest)
    return len(rows)


def run_wbc_bench(mode: str, progress) -> dict[str, Any]:
    if "biped" not in [p.name for p in paths.generated_dir().iterdir()]:
        return {"skipped": "the biped is not generated"}
    work = paths.build_dir() / "bench" / "wbc"
    work.mkdir(parents=True, exist_ok=True)
    progress(f"bench: recording {WALK_S[mode]} s of the biped walk for the WBC tick")
    n = record_inputs(WALK_S[mode], work / "inputs.bin")
    exe = work / "wbc_tick"
    srcs = model_c_files("biped")
    flags = [*STRICT, *host.OPT]
    cmd = [require(host.CC), *flags, f"-I{srcs[0].parent}", str(HERE / "wbc_tick.c"), *map(str, srcs)]
    run([*cmd, "-o", str(exe), "-lm"])
    proc = subprocess.run([str(exe), str(work / "inputs.bin"), str(PASSES[mode])], capture_output=True, text=True)
    if proc.returncode != 0:
        return {"skipped": f"harness failed: {proc.stderr.strip()}"}
    data = json.loads(proc.stdout)
    tick, asm, its = (np.asarray(data[k], dtype=float) for k in ("tick_ns", "assembly_ns", "iterations"))
    out = {
        "ticks": n,
        "passes": data["passes"],
        "tick_ns_median": float(np.median(tick)),
        "tick_ns_p99": float(np.percentile(tick, 99)),
        "assembly_ns_median": float(np.median(asm)),
        "assembly_ns_p99": float(np.percentile(asm, 99)),
        "iterations_median": float(np.median(its)),
        "iterations_max": int(its.max()),
        "failed_ticks": bool(data["failed"]),
        "flags": " ".join(flags),
    }
    progress(
        f"bench: biped WBC tick {out['tick_ns_median'] / 1000:.1f} us median, {out['tick_ns_p99'] / 1000:.1f} us p99 "
        f"(assembly {out['assembly_ns_median'] / 1000:.1f} us) over {n} ticks x {data['passes']}"
    )
    return out


def markdown(bench: dict) -> list[str]:
    w = bench.get("wbc_tick")
    if not w:
        return []
    if "skipped" in w:
        return ["### Biped WBC tick", "", f"skipped: {w['skipped']}", ""]
    return [
        "### Biped WBC tick (generated QP assembly + embedded solve + torques, native, logged walk)",
        "",
        f"{w['ticks']} consecutive ticks of the walk replayed {w['passes']} times with warm starts; `{w['flags']}`.",
        "",
        "| | median [us] | p99 [us] |",
        "|---|---|---|",
        f"| whole tick | {w['tick_ns_median'] / 1000:.1f} | {w['tick_ns_p99'] / 1000:.1f} |",
        f"| assembly alone | {w['assembly_ns_median'] / 1000:.1f} | {w['assembly_ns_p99'] / 1000:.1f} |",
        "",
        f"Solver iterations per tick: median {w['iterations_median']:.0f}, max {w['iterations_max']}.",
        "",
    ]
