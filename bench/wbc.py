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

from base import paths
from base.contract import QP_INF
from codegen.build import require, run
from codegen.targets import STRICT, host
from codegen.targets.host.build import build_host
from sim.biped.campaign import walk_ticks
from sim.biped.run import DT

HERE = Path(__file__).resolve().parent
WALK_S = {"quick": 2.5, "full": 4.5}
PASSES = {"quick": 2, "full": 5}


def record_inputs(t_max: float, dest: Path) -> list[dict]:
    """Simulate the walk for ``t_max`` s and write the ticks' inputs (doubles) to ``dest``; returns them."""
    inputs = walk_ticks(round(t_max / DT), first=0)
    rows = [np.concatenate([d["q"], d["v"], d["ref"], d["tau_prev"]]) for d in inputs]
    np.asarray(rows, dtype=np.float64).tofile(dest)
    return inputs


def run_wbc_bench(mode: str, progress) -> dict[str, Any]:
    if not (paths.generated_dir() / "biped" / "manifest.json").is_file():
        return {"skipped": "the biped is not generated"}
    work = paths.build_dir() / "bench" / "wbc"
    work.mkdir(parents=True, exist_ok=True)
    progress(f"bench: recording {WALK_S[mode]} s of the biped walk for the WBC tick")
    inputs = record_inputs(WALK_S[mode], work / "inputs.bin")
    n = len(inputs)
    exe = work / "wbc_tick"
    lib = build_host("biped", "double")  # the library the loop loads (cached): the same code, the same flags
    flags = [*STRICT, *host.OPT]
    gen = paths.generated_dir() / "biped"
    cmd = [require(host.CC), *flags, f"-I{gen}", str(HERE / "wbc_tick.c"), f"-L{lib.parent}", "-lbiped"]
    run([*cmd, f"-Wl,-rpath,{lib.parent}", "-o", str(exe), "-lm"])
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
        "flags": " ".join([*host.CFLAGS]),
    }
    progress(
        f"bench: biped WBC tick {out['tick_ns_median'] / 1000:.1f} us median, {out['tick_ns_p99'] / 1000:.1f} us p99 "
        f"(assembly {out['assembly_ns_median'] / 1000:.1f} us) over {n} ticks x {data['passes']}"
    )
    out["solvers"] = compare_solvers(inputs, progress, 100 if mode == "quick" else 300)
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
        *_solver_table(w.get("solvers")),
    ]


def _solver_table(s: dict | None) -> list[str]:
    if not s:
        return []
    lines = [
        f"The same {s['_qps']} logged WBC QPs through each solver's Python binding, same run (torque error vs DAQP):",
        "",
        "| solver | median [us] | p99 [us] | max torque error [N m] | median torque error [N m] |",
        "|---|---|---|---|---|",
    ]
    for k, v in s.items():
        if k.startswith("_"):
            continue
        errs = f"{v['max_tau_err_nm']:.2g} | {v['median_tau_err_nm']:.2g}" if "max_tau_err_nm" in v else "reference | -"
        lines.append(f"| {k} | {v['us_median']:.0f} | {v['us_p99']:.0f} | {errs} |")
    return [*lines, ""]


def compare_solvers(inputs: list[dict], progress, n_ticks: int = 300) -> dict[str, Any]:
    """The same logged WBC QPs solved by our solver, DAQP and warm-started OSQP, all through Python.

    Times are per solve through each one's Python binding (ours: ctypes), in the same run; torque
    errors are against DAQP's solution (a dual active-set method solving to machine precision).
    """
    import time

    import daqp
    import osqp
    import scipy.sparse as sp

    from codegen.registry import load_model
    from runtime.qp import QPSolver, build_solver

    wbc = load_model("biped").function("wbc_qp")
    step = max(1, len(inputs) // n_ticks)
    qps = []
    for d in inputs[::step][:n_ticks]:
        o = {k: np.asarray(v) for k, v in wbc(**d).items()}
        qps.append((o["H"], o["g"].ravel(), o["A"], o["lo"].ravel(), o["hi"].ravel(), o["T"], o["t0"].ravel()))
    ours = QPSolver(build_solver(paths.build_dir() / "bench"))
    times: dict[str, list[float]] = {"rg_qp": [], "daqp": [], "osqp": []}
    err: dict[str, list[float]] = {"rg_qp": [], "osqp": []}
    solver = None
    for H, g, A, lo, hi, T, t0 in qps:
        sense = np.where(lo == hi, 5, 0).astype(np.int32)
        c0 = time.perf_counter_ns()
        ref, _, flag, _ = daqp.solve(H, g, A, np.minimum(hi, 1e30), np.maximum(lo, -1e30), sense)
        times["daqp"].append((time.perf_counter_ns() - c0) / 1e3)
        if flag != 1:
            raise RuntimeError(f"DAQP failed (exit flag {flag}) on a logged WBC QP")
        c0 = time.perf_counter_ns()
        status, x, _ = ours.solve(H, g, A, lo, hi)
        times["rg_qp"].append((time.perf_counter_ns() - c0) / 1e3)
        tau_ref = T @ ref + t0
        err["rg_qp"].append(float(np.max(np.abs(T @ x + t0 - tau_ref))) if status == 0 else np.inf)
        n, m = H.shape[0], A.shape[0]
        upper = [(i, j) for j in range(n) for i in range(j + 1)]  # CSC order of a dense upper triangle
        p_data = np.array([H[i, j] for i, j in upper])
        a_data = A.ravel(order="F")  # CSC order of a dense matrix
        lo_o, hi_o = np.maximum(lo, -QP_INF), np.minimum(hi, QP_INF)  # rg_qp's 'no bound', as given
        c0 = time.perf_counter_ns()
        if solver is None:  # a dense pattern, so every tick's data fit it: set up once, update after
            rows_p, cols_p = zip(*upper, strict=True)
            P = sp.csc_matrix((p_data, (rows_p, cols_p)), shape=(n, n))
            rows_a, cols_a = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
            Ac = sp.csc_matrix((A.ravel(), (rows_a.ravel(), cols_a.ravel())), shape=(m, n))
            solver = osqp.OSQP()
            solver.setup(P, g, Ac, lo_o, hi_o, verbose=False, warm_starting=True, eps_abs=1e-6, eps_rel=1e-6)
        else:
            solver.update(q=g, l=lo_o, u=hi_o, Px=p_data, Ax=a_data)
        res = solver.solve()
        times["osqp"].append((time.perf_counter_ns() - c0) / 1e3)
        err["osqp"].append(float(np.max(np.abs(T @ res.x + t0 - tau_ref))) if res.x is not None else np.inf)
    out: dict[str, Any] = {
        k: {
            "us_median": float(np.median(v)),
            "us_p99": float(np.percentile(v, 99)),
            **(
                {"max_tau_err_nm": float(np.max(err[k])), "median_tau_err_nm": float(np.median(err[k]))}
                if k in err
                else {}
            ),
        }
        for k, v in times.items()
    }
    out["_qps"] = len(qps)
    progress(
        "bench: WBC QPs through Python: "
        + ", ".join(f"{k} {v['us_median']:.0f} us" for k, v in out.items() if not k.startswith("_"))
    )
    return out
