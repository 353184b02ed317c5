"""A URDF model's fused ``whole_body_terms`` against the separate functions it replaces, in one program.

For a model that generates ``whole_body_terms`` and the functions it equals (:data:`WHOLE_BODY_TERMS`),
:func:`run` links their generated C into ``bench/fused.c.jinja``'s harness and times all six on the same
seeded states, interleaved (a sample is one batch of each, in rotating order). A sample's ratio is the
fused function's ns over the sum of the separate functions' ns of that same sample; the figure is the
median over the samples, with the 10th and 90th percentiles. Straight-line code is sensitive to where the
linker puts it, so the harness is linked in :data:`~bench.pinocchio.N_BUILDS` orders (with the padding of
the Pinocchio harness) and every build's figure is kept. The C is compiled with the flags of the
Pinocchio comparison (:data:`~bench.pinocchio.CFLAGS`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from base import paths
from base.errors import RoughgenError
from bench import native
from bench.pinocchio import CFLAGS, PADDING, link_orders, padding
from codegen.build import require
from codegen.objcache import compile_many
from codegen.render import render_from
from codegen.targets import host
from models.common.urdf_model import WHOLE_BODY_TERMS

HERE = Path(__file__).resolve().parent
FUSED = "whole_body_terms"
#: The harness's name for the separate functions called one after the other on each state.
IN_TURN = "in_turn"
SEED = 20240611
N_SETS = 16
#: (samples, target ns per function's batch) per mode.
MODES = {"quick": (300, 5_000), "full": (3_000, 10_000)}
#: Beyond this relative difference on the first state the harness does not call what it should.
AGREE = 1e-12


class FusedError(RoughgenError, RuntimeError):
    """The fused harness failed to build or run, or a function returned a failure status."""


def applicable(manifest: dict | None) -> bool:
    """Whether the model generates the fused function and every one it replaces."""
    functions = (manifest or {}).get("functions", {})
    return all(name in functions for name in (FUSED, *WHOLE_BODY_TERMS))


def _states(model: str, sampler: Any, n: int = N_SETS) -> list[np.ndarray]:
    """``n`` seeded ``(q, v)`` rows from the fused function's sampler."""
    rng = np.random.default_rng([SEED, int(hashlib.sha256(model.encode()).hexdigest()[:8], 16)])
    rows = []
    for _ in range(n):
        x = sampler(rng)
        rows.append(np.concatenate([np.ravel(x["q"]), np.ravel(x["v"])]).astype(float))
    return rows


def render(model: str, manifest: dict, states: list[np.ndarray]) -> str:
    """The harness's C source with ``states`` baked in."""
    meta = manifest["functions"]
    nq = meta[FUSED]["inputs"][0]["shape"][0]
    offsets = {"q": (0, nq), "v": (nq, meta[FUSED]["inputs"][1]["shape"][0])}
    functions = []
    for name in (FUSED, *WHOLE_BODY_TERMS):
        f = meta[name]
        ports = [
            {"name": p["name"], "offset": offsets[p["name"]][0], "size": offsets[p["name"]][1]} for p in f["inputs"]
        ]
        functions.append({"name": name, "c_name": f["c_name"], "inputs": ports, "first_out": f["outputs"][0]["name"]})
    return render_from(
        HERE,
        "fused.c.jinja",
        model=model,
        exe="fused",
        real=f"{model}_real",
        n_sets=len(states),
        nq=nq,
        nv=offsets["v"][1],
        data=[", ".join(repr(float(x)) for x in row) for row in states],
        functions=functions,
    )


def build(model: str, manifest: dict, sampler: Any) -> list[Path]:
    """``build/bench/<model>/fused/fused-<k>``, one per link order (rebuilt only when an input changes)."""
    gen = paths.generated_dir() / model
    folder = paths.build_dir() / "bench" / model / "fused"
    folder.mkdir(parents=True, exist_ok=True)
    harness = native.write_changed(folder / "harness.c", render(model, manifest, _states(model, sampler)))
    cc = require(host.CC)
    flags = [*CFLAGS, f"-I{gen}"]
    names = (FUSED, *WHOLE_BODY_TERMS)
    sources = [harness, *(gen / manifest["functions"][n]["file"] for n in names)]
    pads = [native.write_changed(folder / f"pad{k}.c", padding(k, nbytes)) for k, nbytes in enumerate(PADDING)]
    objects = {src: folder / f"{src.stem}.o" for src in [*sources, *pads]}
    compile_many(cc, flags, list(objects.items()))
    generated = [objects[s] for s in sources[1:]]
    exes = []
    for k, order in enumerate(link_orders(objects[harness], None, generated, [objects[p] for p in pads])):
        exe = folder / f"fused-{k}"
        native.step([cc, *map(str, order), "-o", str(exe), "-lm"], order, exe)
        exes.append(exe)
    return exes


def _one(exe: Path, samples: int, target_ns: int) -> dict[str, Any]:
    res = native.run_json([str(exe), str(samples), str(target_ns)], FusedError)
    if res["status"] != 0:
        raise FusedError(f"{exe}: a function returned status {res['status']} on the benchmark states")
    if res["status_after"] != 0:
        raise FusedError(f"{exe}: a function returned status {res['status_after']} on the first state")
    first = res["first_state"]
    alone = np.concatenate([np.asarray(first[n], dtype=float) for n in WHOLE_BODY_TERMS])
    fused = np.asarray(first[FUSED], dtype=float)
    off = float(np.max(np.abs(fused - alone)) / max(1.0, float(np.max(np.abs(alone)))))
    if fused.shape != alone.shape or off > AGREE:
        raise FusedError(f"{exe}: the fused function and the separate ones disagree (max rel diff {off:.2e})")
    ns = {name: np.asarray(f["ns"], dtype=float) for name, f in res["functions"].items()}
    in_turn, each = ns.pop(IN_TURN), sum(ns[n] for n in WHOLE_BODY_TERMS)
    ratio = ns[FUSED] / in_turn
    return {
        "ratio": round(float(np.median(ratio)), 3),
        "ratio_p10": round(float(np.percentile(ratio, 10)), 3),
        "ratio_p90": round(float(np.percentile(ratio, 90)), 3),
        "ratio_alone": round(float(np.median(ns[FUSED] / each)), 3),
        "fused_ns": round(float(np.median(ns[FUSED])), 1),
        "in_turn_ns": round(float(np.median(in_turn)), 1),
        "alone_ns": round(float(np.median(each)), 1),
        "max_rel_diff": off,
        "ns": {n: round(float(np.median(x)), 1) for n, x in ns.items()},
    }


def run(model: str, manifest: dict, sampler: Any, mode: str) -> dict[str, Any]:
    """The ``fused.<model>`` entry of ``out/bench.json``: per build and over the builds."""
    samples, target_ns = MODES[mode]
    builds = [_one(exe, samples, target_ns) for exe in build(model, manifest, sampler)]
    ratios = [b["ratio"] for b in builds]

    def over_builds(key: str) -> float:
        return round(float(np.median([b[key] for b in builds])), 3)

    return {
        "ratio": round(float(np.median(ratios)), 3),
        "ratio_builds": ratios,
        "ratio_alone": over_builds("ratio_alone"),
        "fused_ns": over_builds("fused_ns"),
        "in_turn_ns": over_builds("in_turn_ns"),
        "alone_ns": over_builds("alone_ns"),
        "builds": builds,
        "samples": samples,
        "states": N_SETS,
        "flags": " ".join(CFLAGS),
    }


def summary(row: dict[str, Any]) -> str:
    if "skipped" in row:
        return f"skipped: {row['skipped']}"
    return (
        f"{row['fused_ns']:.0f} ns fused vs {row['in_turn_ns']:.0f} ns for the separate functions in turn: "
        f"{row['ratio']:.2f} x (builds {', '.join(f'{r:.2f}' for r in row['ratio_builds'])}); "
        f"{row['ratio_alone']:.2f} x the sum of each timed alone ({row['alone_ns']:.0f} ns)"
    )


def markdown(bench: dict[str, Any]) -> list[str]:
    rows = bench.get("fused") or {}
    if not rows:
        return []
    lines = [
        "### Fused whole-body terms",
        "",
        f"`<model>_{FUSED}` (M, b, J, Jdot_v, com at one state) against {', '.join(WHOLE_BODY_TERMS)}, all timed "
        "in one program on the same states, interleaved. *In turn*: the five called one after the other on "
        "each state, as a caller without the fused function would; a sample's ratio is the fused ns over the "
        "in-turn ns of that sample (median over the samples, 10th-90th percentile, per link order). *Each "
        "alone*: the sum of each function timed in a batch of its own (its code then stays in the "
        "instruction cache, as it does not in a tick). The C at the flags of the Pinocchio comparison.",
        "",
        "| model | fused [ns] | in turn [ns] | ratio (median of builds) | per build: median (p10-p90) "
        "| each alone, summed [ns] | ratio to it |",
        "|---|---|---|---|---|---|---|",
    ]
    for model, row in sorted(rows.items()):
        if "skipped" in row:
            lines.append(f"| {model} | skipped: {row['skipped']} | | | | | |")
            continue
        per = "; ".join(f"{b['ratio']:.3f} ({b['ratio_p10']:.3f}-{b['ratio_p90']:.3f})" for b in row["builds"])
        lines.append(
            f"| {model} | {row['fused_ns']:.0f} | {row['in_turn_ns']:.0f} | {row['ratio']:.3f} | {per} "
            f"| {row['alone_ns']:.0f} | {row['ratio_alone']:.3f} |"
        )
    return [*lines, ""]
