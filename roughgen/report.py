"""``roughgen report``: ``out/report.md`` from the figures the commands and tests wrote to ``out/``."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from base import paths
from base.owned import write_file
from bench.fused import markdown as fused_markdown
from bench.pinocchio import markdown as pinocchio_markdown
from bench.qp import markdown as qp_markdown
from bench.scaling import markdown as scaling_markdown
from bench.sweep_engine import markdown as sweep_markdown
from bench.wbc import markdown as wbc_markdown
from codegen.registry import model_names
from codegen.render import render_from
from sim.robots import ROBOTS


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _figures(row: dict) -> str:
    """A benchmark row's static figures: floating-point instructions, and its maths library calls."""
    if row.get("fp_instructions") is None:
        return "-"
    calls = ", ".join(f"{k} {v}" for k, v in sorted(row.get("libm_calls", {}).items()))
    return f"{row['fp_instructions']}" + (f" ({calls})" if calls else "")


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def duration_line(seconds: float, cores: int | None) -> str:
    """What the demo took, for the report's head: ``seconds`` from the start of ``make demo``."""
    m, s = divmod(round(seconds), 60)
    on = f" on {cores} cores" if cores else ""
    return f"This `make demo` took {m} min {s:02d} s{on}, from its start to this report, set-up included."


def flat(data: object, prefix: str = "") -> list[tuple[str, str]]:
    """A recorded check as table rows: nested keys joined with ``.``, lists of numbers on one line."""
    if isinstance(data, dict):
        return [row for k, v in sorted(data.items()) for row in flat(v, f"{prefix}.{k}" if prefix else str(k))]
    if isinstance(data, list) and not all(isinstance(x, (int, float)) for x in data):
        return [row for i, v in enumerate(data) for row in flat(v, f"{prefix}[{i}]")]
    if isinstance(data, list):
        return [(prefix, ", ".join(_fmt(x) for x in data))]
    return [(prefix, _fmt(data))]


def summary(out: Path, started: float | None = None) -> dict:
    """What the report shows, as data: the demo's duration, the target runs, the benchmark rows, the
    checks the test suite recorded, and each simulated robot's section."""
    deploy = {name: _load(out / "deploy" / name / "report.json") for name in model_names()}
    for name in model_names():  # a generated function run on its own (run-target --function)
        for f in sorted((out / "deploy").glob(f"{name}-*/report.json")):
            d = _load(f)
            if d and d.get("function"):
                deploy[f"{name}: {d['function']}()"] = d
    bench = _load(out / "bench.json")
    checks_dir = out / "checks"
    checks = (
        {f.stem: flat(json.loads(f.read_text())) for f in sorted(checks_dir.glob("*.json"))}
        if checks_dir.is_dir()
        else {}
    )
    rows = []
    for k, v in sorted((bench or {}).items()):
        if "." not in k:  # a function's row is "model.function"; the other keys are the bench's sections
            continue
        rows.append(
            [
                k,
                *(_fmt(v.get(f)) for f in ("c_ns_median", "c_ns_p99", "casadi_ns_median", "numpy_ns_median")),
                _fmt(v.get("speedup_vs_numpy")),
                _fmt(v.get("speedup_vs_casadi")),
                _figures(v),
            ]
        )
    return {
        "duration": duration_line(time.time() - started, os.cpu_count()) if started is not None else None,
        "deploy": {
            name: None if d is None else {**d, "max_rel_err": _fmt(d["max_rel_err"])} for name, d in deploy.items()
        },
        "bench": rows if bench else None,
        "bench_more": [
            *pinocchio_markdown(bench),
            *scaling_markdown(bench),
            *fused_markdown(bench),
            *wbc_markdown(bench),
            *qp_markdown(bench),
            *sweep_markdown(bench),
        ]
        if bench
        else [],
        "checks": checks,
        "robots": ["\n".join(robot.section(out)) for robot in ROBOTS.values()],
        "sweeps": {f.parent.name: json.loads(f.read_text()) for f in sorted((out / "sweeps").glob("*/summary.json"))},
    }


def write_report(started: float | None = None) -> Path:
    """``out/report.md`` (from ``report.md.jinja`` over :func:`summary`); ``started`` (seconds since the
    epoch): when ``make demo`` began, for its duration."""
    out = paths.out_dir()
    text = render_from(Path(__file__).resolve().parent, "report.md.jinja", **summary(out, started))
    return write_file(out / "report.md", text)
