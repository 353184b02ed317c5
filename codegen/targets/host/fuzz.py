"""Sanitizer fuzzing of a generated model: every function, thousands of hostile inputs.

Reusable by every model: the harness is rendered from the manifest, so a new
model plugs in with no code of its own. A model's hand-written target tick (the
biped's whole-body QP tick: assembly, embedded solver, fallback) is driven too,
with three kinds of input in turn: hostile draws, inputs from the tick's own
sampler (so the solver really iterates, warm-started from the previous tick),
and such inputs with a few entries made hostile.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np

from base import paths
from base.contract import RG_QP
from base.proc import BuildError, require, run
from codegen.contract_c import write_header
from codegen.generate import read_manifest
from codegen.registry import load_model
from codegen.render import render
from codegen.targets import STRICT, host
from models.common.spec import ModelDef, TargetTick

#: Sampled inputs of the target tick embedded in the harness.
TICK_ROWS = 16

#: -O0: sanitizers see every access as written, and the large generated kernels compile four times faster.
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O0"]


def build_fuzzer(
    model: str,
    out_dir: Path,
    iterations: int,
    seed: int = 1,
    precision: str = "double",
    mdef: ModelDef | None = None,
) -> Path:
    """Render the harness for ``model`` and compile it with ASan and UBSan (``mdef``: the model, if the
    caller has it built already; it is needed for the target tick's sampler)."""
    manifest = read_manifest(model)
    if manifest is None:
        raise BuildError(f"model '{model}' is not generated (run `roughgen generate {model}`)")
    out_dir.mkdir(parents=True, exist_ok=True)
    src = out_dir / "fuzz.c"
    tick = (mdef or load_model(model)).target_tick
    src.write_text(
        render(
            "host/fuzz.c.jinja",
            model=model,
            seed=seed,
            iterations=iterations,
            functions=[m["c_name"] for m in manifest["functions"].values()],
            controllers=[m["c_step"][: -len("_step")] for m in manifest["controllers"].values()],
            tick=tick,
            tick_rows=_tick_rows(tick, seed) if tick is not None else [],
        )
    )
    gen = paths.generated_dir() / model
    exe = out_dir / "fuzz"
    single = ["-DROUGHGEN_SINGLE"] if precision == "single" else []
    run(
        [
            require(host.CC),
            *STRICT,
            *single,
            *SANITIZE,
            f"-I{gen}",
            str(src),
            *map(str, sorted(gen.glob("*.c"))),
            "-o",
            str(exe),
            "-lm",
        ]
    )
    return exe


def _tick_rows(tick: TargetTick, seed: int, n: int = TICK_ROWS) -> list[str]:
    """``n`` inputs from the tick's sampler, each flattened in the order of ``tick.inputs``, as C literals."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        x = tick.sample(rng)
        flat = np.concatenate([np.ravel(np.asarray(x[name], dtype=float)) for name, _ in tick.inputs])
        rows.append(", ".join(f"{v:.17g}" for v in flat))
    return rows


def calls_per_iteration(model: str, mdef: ModelDef) -> int:
    """Calls the harness makes per iteration: every function, every controller step, the target tick."""
    manifest = read_manifest(model) or {"functions": {}, "controllers": {}}
    return len(manifest["functions"]) + len(manifest["controllers"]) + (mdef.target_tick is not None)


def run_fuzzer(exe: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, ASAN_OPTIONS="abort_on_error=1:detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1")
    return subprocess.run([str(exe)], capture_output=True, text=True, env=env, timeout=600)


#: The solver's limits in its fuzz build: small problems, many of them.
QP_FUZZ_N, QP_FUZZ_M = 12, 24


def qp_fuzz(out_dir: Path, iterations: int, seed: int = 1, precision: str = "double") -> str:
    """The embedded QP solver alone under ASan and UBSan on ``iterations`` hostile problems
    (``qp_fuzz.c``); returns its summary line, raises :class:`BuildError` on a broken promise."""
    out_dir.mkdir(parents=True, exist_ok=True)
    inc = write_header(out_dir, RG_QP.header)
    exe = out_dir / f"qp_fuzz_{precision}"
    single = ["-DROUGHGEN_SINGLE"] if precision == "single" else []
    limits = [f"-DRG_QP_MAX_N={QP_FUZZ_N}", f"-DRG_QP_MAX_M={QP_FUZZ_M}"]
    shared = paths.runtime_c_dir() / "shared"
    src = [str(Path(__file__).with_name("qp_fuzz.c")), str(shared / "rg_qp.c")]
    cmd = [require(host.CC), *STRICT, *single, *SANITIZE, *limits, f"-I{inc}", f"-I{shared}", *src, "-o", str(exe)]
    run([*cmd, "-lm"])
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    r = subprocess.run([str(exe), str(iterations), str(seed)], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise BuildError(f"the QP solver's fuzz failed: {(r.stdout + r.stderr).strip()[-2000:]}")
    return r.stdout.strip()
