"""``roughgen bench``: generated C vs CasADi vs numpy, timed in one run, written to ``out/bench.json``.

Rows come from each generated model's manifest (every function; a controller's
function is timed through its ``*_step()``). All three backends get the same
seeded input sets and the same statistic: a sample is the mean time per call
of a batch sized to last at least ``target_ns`` (to beat timer resolution);
medians and 99th percentiles are taken over the samples.

For a model with a URDF and generated ``mass_matrix`` + ``bias_forces`` (the biped), a ``pinocchio``
section compares the two, called one after the other, with Pinocchio's ``crba`` + ``rnea`` on the same
states, both timed in one native harness with the same statistic and optimisation flags
(:mod:`bench.pinocchio`); it is skipped, with the reason, when Pinocchio's C++ SDK is missing or the
harness does not build.
"""

from __future__ import annotations

import concurrent.futures
import gc
import hashlib
import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from base import paths
from base.errors import RoughgenError
from base.owned import write_file
from bench import fused as fused_bench
from bench import native, sweep_engine
from bench import pinocchio as pin_bench
from bench import qp as qp_bench
from bench.scaling import run_scaling
from bench.wbc import run_wbc_bench
from codegen.build import BuildError, precision_flags, require, run
from codegen.objcache import compile_many
from codegen.objstats import library_figures
from codegen.registry import load_model
from codegen.render import render_from
from codegen.targets import host
from runtime.loader import port_shape

Progress = Callable[[str], None]
Sampler = Callable[[np.random.Generator], dict[str, Any]]

#: The same compiler and optimisation as the host library the loader opens (strict warnings on).
CC = host.CC
#: The host library's flags: the function is timed as the loader runs it (and its object is shared with
#: the library's through the object cache).
CFLAGS = host.CFLAGS
SEED = 20240611
N_SETS = 16
#: (C samples, Python samples, target ns per sample) per mode.
MODES = {"quick": (1000, 400, 20_000), "full": (20_000, 5_000, 50_000)}


class BenchError(RoughgenError, RuntimeError):
    """A harness failed to build or run, or a call returned a failure status."""


@dataclass(frozen=True)
class Row:
    """One benchmarked function: its manifest entry and, for a controller, the step API."""

    model: str
    name: str
    meta: dict
    controller: dict | None = None

    @property
    def key(self) -> str:
        return f"{self.model}.{self.name}"

    @property
    def entry(self) -> str:
        return self.controller["c_step"] if self.controller else self.meta["c_name"]


# --- inputs -----------------------------------------------------------------------------------


def _sixtrack_refs() -> dict[str, Callable[..., Any]]:
    from bench.numpy_ref import REF

    return REF.functions()


#: Per model: numpy reference functions by function name (optional, per function).
NUMPY_REFS: dict[str, Callable[[], dict[str, Callable[..., Any]]]] = {"sixtrack": _sixtrack_refs}


def input_sets(row: Row, sampler: Sampler | None, n: int = N_SETS, seed: int = SEED) -> list[list[Any]]:
    """``n`` seeded input sets from the model's ``sampler`` for the function (ports it does not name, or
    all without one, standard normal), each a list in the manifest's input order (floats for scalars)."""
    rng = np.random.default_rng([seed, int(hashlib.sha256(row.key.encode()).hexdigest()[:8], 16)])
    sets = []
    for _ in range(n):
        pool = sampler(rng) if sampler else {}
        args: list[Any] = []
        for port in row.meta["inputs"]:
            shape = port_shape(port)
            val = np.asarray(pool[port["name"]], dtype=float) if port["name"] in pool else rng.normal(size=shape)
            val = val.reshape(shape)
            args.append(float(val) if shape == () else val)
        sets.append(args)
    return sets


# --- rows -------------------------------------------------------------------------------------


def rows(models: list[str] | None = None) -> list[Row]:
    """Every function of every generated model, in manifest order."""
    from codegen.generate import read_manifest
    from codegen.registry import model_names

    out = []
    for model in models or model_names():
        manifest = read_manifest(model)
        if manifest is None:
            continue
        step = {c["function"]: c for c in manifest.get("controllers", {}).values()}
        for name, meta in manifest["functions"].items():
            out.append(Row(model, name, meta, step.get(name)))
    return out


def find_row(model: str, function: str) -> Row:
    for r in rows([model]):
        if r.name == function:
            return r
    raise BenchError(f"no generated function '{function}' in model '{model}' (run `roughgen generate {model}`)")


# --- C ----------------------------------------------------------------------------------------


def render_harness(row: Row, sets: list[list[Any]]) -> str:
    """C source of the timing program for ``row`` with ``sets`` baked in."""
    ports, offset = [], 0
    for port in row.meta["inputs"]:
        size = port["shape"][0] * port["shape"][1]
        ports.append({"name": port["name"], "offset": offset, "size": size})
        offset += size
    mem_names = set(row.controller["memory"]) if row.controller else set()
    outputs = row.meta["outputs"]
    if row.controller:
        outputs = [o for o in outputs if o["name"] not in set(row.controller["memory"].values())]
    base = row.entry[: -len("_step")] if row.controller else row.entry
    data = [", ".join(repr(float(x)) for a in s for x in np.ravel(a)) for s in sets]
    return render_from(
        Path(__file__).resolve().parent,
        "harness.c.jinja",
        entry=row.entry,
        exe=row.name,
        model=row.model,
        real=f"{row.model}_real",
        n_sets=len(sets),
        set_size=offset,
        data=data,
        in_type=f"{base}_step_in" if row.controller else f"{base}_in",
        out_type=f"{base}_step_out" if row.controller else f"{base}_out",
        mem_type=f"{base}_mem" if row.controller else None,
        init=f"{base}_init",
        inputs=[p for p in ports if p["name"] not in mem_names],
        memory=[p for p in ports if p["name"] in mem_names],
        first_out=outputs[0]["name"],
    )


def build_harness(row: Row, sets: list[list[Any]], precision: str = "double") -> Path:
    """Compile ``build/bench/<model>/<function>/bench`` (rebuilt only when its inputs change)."""
    gen = paths.generated_dir() / row.model
    src = gen / row.meta["file"]
    folder = paths.build_dir() / "bench" / row.model / f"{row.name}-{precision}"
    folder.mkdir(parents=True, exist_ok=True)
    harness = native.write_changed(folder / "harness.c", render_harness(row, sets))
    exe = folder / "bench"
    cc = require(CC)
    flags = [*CFLAGS, *precision_flags(precision), f"-I{gen}"]
    objs = [folder / "harness.o", folder / "function.o"]
    link = [cc, *map(str, objs), "-o", str(exe), "-lm"]
    h = hashlib.sha256(" ".join([cc, *flags, *link]).encode())
    for f in [harness, src, *sorted(gen.glob("*.h"))]:
        h.update(f.read_bytes())
    stamp = folder / "bench.stamp"
    if exe.is_file() and stamp.is_file() and stamp.read_text() == h.hexdigest():
        return exe
    compile_many(cc, flags, [(harness, objs[0]), (src, objs[1])])
    run(link)
    stamp.write_text(h.hexdigest())
    return exe


def run_harness(exe: Path, samples: int, target_ns: int) -> tuple[list[float], int]:
    """Run a built harness: per-sample ns per call and the batch size."""
    res = native.run_json([str(exe), str(samples), str(target_ns)], BenchError)
    if res["status"] != 0:
        raise BenchError(f"{exe}: the function returned status {res['status']} on the benchmark inputs")
    return [float(x) for x in res["ns"]], int(res["batch"])


def time_c(model: str, function: str, samples: int = 1000, target_ns: int = 20_000) -> dict[str, float]:
    """Build and run the C harness of one function: ``median_ns``, ``p99_ns``, ``batch``."""
    row = find_row(model, function)
    sets = input_sets(row, load_model(model).samplers.get(function))
    ns, batch = run_harness(build_harness(row, sets), samples, target_ns)
    return {"median_ns": float(np.median(ns)), "p99_ns": float(np.percentile(ns, 99)), "batch": float(batch)}


# --- Python -----------------------------------------------------------------------------------


def time_python(fn: Callable[..., Any], sets: list[list[Any]], samples: int, target_ns: int) -> tuple[list[float], int]:
    """Same statistic as the C harness for a Python callable (garbage collection paused)."""
    n = len(sets)

    def batch_ns(batch: int) -> float:
        t0 = time.perf_counter_ns()
        for i in range(batch):
            fn(*sets[i % n])
        return (time.perf_counter_ns() - t0) / batch

    was_enabled = gc.isenabled()
    gc.disable()
    try:
        batch_ns(2 * n)
        batch = 1
        while batch < 1 << 20 and batch_ns(batch) * batch < target_ns:
            batch *= 2
        return [batch_ns(batch) for _ in range(samples)], batch
    finally:
        if was_enabled:
            gc.enable()


# --- the bench --------------------------------------------------------------------------------


def _stats(ns: list[float]) -> tuple[float, float]:
    return round(float(np.median(ns)), 3), round(float(np.percentile(ns, 99)), 3)


def _compiler() -> str:
    proc = subprocess.run([require(CC), "--version"], capture_output=True, text=True)
    return proc.stdout.splitlines()[0] if proc.stdout else CC


def _previous(path: Path) -> dict[str, Any]:
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return old if isinstance(old, dict) else {}


def _merge(old: dict[str, Any], new: dict[str, Any], models: list[str] | None, scaling: bool) -> dict[str, Any]:
    """``new`` over ``old``: with ``models`` only those models' entries are replaced; a scaling table
    from an earlier run is kept unless this run made one."""
    if models:
        merged = {k: v for k, v in old.items() if not k.startswith("_") and k.split(".")[0] not in models}
        merged.update({k: v for k, v in new.items() if k not in ("pinocchio", "fused")})
        for section in ("pinocchio", "fused"):
            kept = {m: r for m, r in old.get(section, {}).items() if m not in models}
            kept.update(new.get(section, {}))
            if kept:
                merged[section] = kept
    else:
        merged = dict(new)
    if not scaling and "scaling" in old:
        merged["scaling"] = old["scaling"]
    return merged


def run_bench(
    quick: bool = False, progress: Progress = print, models: list[str] | None = None, scaling: bool = False
) -> dict:
    """Time every generated function in C, CasADi and (where there is one) numpy, each URDF model's
    dynamics against Pinocchio and, with ``scaling``, the scaling table; write ``out/bench.json``."""
    mode = "quick" if quick else "full"
    c_samples, py_samples, target_ns = MODES[mode]
    todo = rows(models)
    if not todo:
        raise BenchError("nothing to benchmark: no generated models (run `roughgen generate`)")
    from codegen.generate import read_manifest

    manifests = {m: read_manifest(m) for m in sorted({r.model for r in todo})}
    pin_models = [m for m in manifests if pin_bench.urdf_of(m) is not None]
    also = f" and the Pinocchio harness ({', '.join(pin_models)})" if pin_models and not quick else ""
    mdefs = {}
    for m in manifests:  # the inputs come from each model's own samplers
        progress(f"bench: building the CasADi model '{m}'")
        mdefs[m] = load_model(m)
    sets = {r.key: input_sets(r, mdefs[r.model].samplers.get(r.name)) for r in todo}
    progress(f"bench ({mode}): compiling {len(todo)} C harnesses{also}")
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        # the slow one first; --quick uses a harness built earlier but compiles none
        pin_jobs = [pool.submit(pin_bench.build, m, manifests[m], not quick) for m in pin_models]
        exes = list(pool.map(lambda r: build_harness(r, sets[r.key]), todo))
        pin_built = [job.result() for job in pin_jobs]
    result: dict[str, Any] = {}
    batches: dict[str, dict[str, int]] = {}
    refs_of = {m: NUMPY_REFS[m]() if m in NUMPY_REFS else {} for m in manifests}
    for row, exe in zip(todo, exes, strict=True):
        model, refs, row_sets = mdefs[row.model], refs_of[row.model], sets[row.key]
        c_ns, c_batch = run_harness(exe, c_samples, target_ns)
        ca_ns, ca_batch = time_python(model.function(row.name), row_sets, py_samples, target_ns)
        (c_med, c_p99), (ca_med, ca_p99) = _stats(c_ns), _stats(ca_ns)
        np_med: float | None = None
        np_p99: float | None = None
        batches[row.key] = {"c": c_batch, "casadi": ca_batch}
        if row.name in refs:
            np_ns, batches[row.key]["numpy"] = time_python(refs[row.name], row_sets, py_samples, target_ns)
            np_med, np_p99 = _stats(np_ns)
        c_name = row.meta["c_name"]
        fig = library_figures([exe], [c_name])[c_name]  # the code just timed, as its harness links it
        result[row.key] = {
            "fp_instructions": fig.fp,
            "libm_calls": fig.libm,
            "c_ns_median": c_med,
            "c_ns_p99": c_p99,
            "casadi_ns_median": ca_med,
            "casadi_ns_p99": ca_p99,
            "numpy_ns_median": np_med,
            "numpy_ns_p99": np_p99,
            "speedup_vs_numpy": round(np_med / c_med, 2) if np_med is not None else None,
            "speedup_vs_casadi": round(ca_med / c_med, 2),
        }
        np_txt = f"{np_med / 1000:.2f} us" if np_med is not None else "-"
        progress(f"bench: {row.key:<26} C {c_med / 1000:8.3f} us   CasADi {ca_med / 1000:8.2f} us   numpy {np_txt}")
    pinocchio: dict[str, Any] = {}
    for m, built in zip(pin_models, pin_built, strict=True):
        if isinstance(built, pin_bench.Skip):
            pinocchio[m] = {"skipped": built.reason}
        else:
            try:
                pinocchio[m] = pin_bench.run(built, c_samples, target_ns)
            except pin_bench.HarnessError as exc:
                pinocchio[m] = {"skipped": str(exc)}
        progress(f"bench: {m} vs Pinocchio: {pin_bench.summary(pinocchio[m])}")
    if pinocchio:
        result["pinocchio"] = pinocchio
    fused_rows: dict[str, Any] = {}
    for m, manifest in manifests.items():
        if manifest is not None and fused_bench.applicable(manifest):
            progress(f"bench: {m}.{fused_bench.FUSED} against the separate functions, one program")
            try:
                fused_rows[m] = fused_bench.run(m, manifest, mdefs[m].samplers[fused_bench.FUSED], mode)
            except (fused_bench.FusedError, BuildError) as exc:
                fused_rows[m] = {"skipped": str(exc)}
            progress(f"bench: {m} fused: {fused_bench.summary(fused_rows[m])}")
    if fused_rows:
        result["fused"] = fused_rows
    if not models or "biped" in models:
        result["wbc_tick"] = run_wbc_bench(mode, progress)
    if not models:
        progress(f"bench: the sweep engine on {sweep_engine.ROWS} rows that do nothing (serial, 1 and 2 local workers)")
        result["sweep_engine"] = sweep_engine.measure()
        progress("bench: the QP solver against its peers (Maros-Meszaros n <= 200, random dense QPs)")
        result["qp"] = qp_bench.run(progress, quick=quick)
    if scaling:
        progress("bench: the scaling table (robots of 18 to 66 velocities against Pinocchio)")
        result["scaling"] = run_scaling(progress)
    result["_meta"] = {
        "mode": mode,
        "samples": {"c": c_samples, "casadi": py_samples, "numpy": py_samples},
        "sample_target_ns": target_ns,
        "statistic": "a sample is the mean ns per call over a batch lasting >= sample_target_ns; "
        "median and p99 over the samples",
        "batch_sizes": batches,
        "input_sets": N_SETS,
        "seed": SEED,
        "c_entry_points": {r.key: r.entry for r in todo},
        "compiler": _compiler(),
        "cflags": [*CFLAGS, *precision_flags("double")],
        "precision": "double",
        "casadi_call": "Function(*numpy arrays) -> DM, in-process",
        "versions": {
            "python": platform.python_version(),
            "casadi": metadata.version("casadi"),
            "numpy": np.__version__,
        },
        "machine": f"{platform.system()} {platform.machine()}",
    }
    if pin_models:
        result["_meta"]["pinocchio"] = pin_bench.meta([b for b in pin_built if isinstance(b, pin_bench.Built)])
    out = paths.out_dir() / "bench.json"
    result = _merge(_previous(out), result, models, scaling)
    write_file(out, json.dumps(result, indent=2, sort_keys=True) + "\n")
    progress(f"bench: wrote {out}")
    return result
