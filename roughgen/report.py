"""``roughgen report``: ``out/report.md`` from the figures the commands and tests wrote to ``out/``."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from bench.pinocchio import markdown as pinocchio_markdown
from bench.wbc import markdown as wbc_markdown
from codegen import paths
from models.registry import model_names
from sim.robots import ROBOTS


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def duration_line(seconds: float, cores: int | None) -> str:
    """What the demo took, for the report's head: ``seconds`` from the start of ``make demo``."""
    m, s = divmod(round(seconds), 60)
    on = f" on {cores} cores" if cores else ""
    return f"This `make demo` took {m} min {s:02d} s{on}, from its start to this report, set-up included."


def write_report(started: float | None = None) -> Path:
    """``out/report.md``; ``started`` (seconds since the epoch): when ``make demo`` began, for its duration."""
    out = paths.out_dir()
    lines = ["# roughgen report", "", "Figures measured by `make demo` / `make test` on this machine."]
    if started is not None:
        lines += ["", duration_line(time.time() - started, os.cpu_count())]
    lines.append("")
    lines += ["## Cortex-M4F (QEMU mps2-an386) single precision vs host double", ""]
    lines += [
        "| model | precision | vectors | max rel err | flash B | RAM B | instructions / ctrl_step | misses |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in model_names():
        dep = _load(out / "deploy" / name / "report.json")
        if dep:
            lines.append(
                f"| {name} | {dep['precision']} | {dep['vectors']} | {_fmt(dep['max_rel_err'])} | "
                f"{dep['flash_bytes']} | {dep['ram_bytes']} | {dep['instr_per_step']} | {dep['deadline_misses']} |"
            )
        else:
            lines.append(f"| {name} | not run (`roughgen run-target {name}`) | | | | | | |")
    lines.append("")
    bench = _load(out / "bench.json")
    lines += ["## Benchmark (medians, ns per call, same run)", ""]
    if bench:
        lines += ["| function | C | C p99 | CasADi | numpy | vs numpy | vs CasADi |", "|---|---|---|---|---|---|---|"]
        for k, v in sorted(bench.items()):
            if k.startswith("_") or k in ("pinocchio", "wbc_tick"):
                continue
            lines.append(
                f"| {k} | {_fmt(v['c_ns_median'])} | {_fmt(v['c_ns_p99'])} | {_fmt(v['casadi_ns_median'])} | "
                f"{_fmt(v.get('numpy_ns_median'))} | {_fmt(v.get('speedup_vs_numpy'))} | "
                f"{_fmt(v.get('speedup_vs_casadi'))} |"
            )
        lines.append("")
        lines += pinocchio_markdown(bench)
        lines += wbc_markdown(bench)
    else:
        lines += ["not run (`roughgen bench`)", ""]
    checks = out / "checks"
    lines += ["## Checks recorded by the test suite", ""]
    found = sorted(checks.glob("*.json")) if checks.is_dir() else []
    for f in found:
        lines += [f"### {f.stem}", "", "```json", f.read_text().strip(), "```", ""]
    if not found:
        lines += ["none yet (run `make test`)", ""]
    for robot in ROBOTS.values():
        lines += robot.section(out)
    path = out / "report.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path
