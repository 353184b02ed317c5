"""The checks every generated model passes, callable from any project's tests.

- :func:`c_vs_casadi`: the generated C against its CasADi original on the model's own samplers
  (standard normal inputs for a function without one), double or single precision.
- :func:`sanitizer_fuzz`: every function and step under ASan and UBSan on thousands of hostile inputs.
- :func:`cortex_m4_build`: the model compiled for the Cortex-M4F (``-Wall -Wextra -Werror -pedantic``).

Each raises :class:`CheckError` with one line naming the model, the function and the figure.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from codegen.build import BuildError, require
from codegen.generate import is_stale
from codegen.registry import load_model, model_names
from codegen.targets.cortex_m4.build import build_cortex_m4
from codegen.targets.host.fuzz import build_fuzzer, calls_per_iteration, run_fuzzer
from models.common.spec import ModelDef
from runtime.host import host_library
from runtime.loader import Library, port_shape

__all__ = [
    "TOLERANCE",
    "CheckError",
    "c_vs_casadi",
    "cortex_m4_build",
    "cross_compiler",
    "model_names",
    "sanitizer_fuzz",
]

#: Largest relative error of the C against CasADi, per precision.
TOLERANCE = {"double": 1e-12, "single": 1e-4}


class CheckError(AssertionError):
    """A check that failed; the message names the model, the function and the figure."""


def _fresh(model: str) -> None:
    why = is_stale(model)
    if why is not None:
        raise CheckError(f"generated/{model} is stale ({why}): run `roughgen generate {model}`")


def draw(mdef: ModelDef, lib: Library, fn_name: str, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """One call's inputs: the model's sampler for the function, else standard normal ones (scalars
    positive and small: they are often tolerances)."""
    if fn_name in mdef.samplers:
        return {k: np.asarray(v, dtype=float) for k, v in mdef.samplers[fn_name](rng).items()}
    out = {}
    for p in lib.manifest["functions"][fn_name]["inputs"]:
        shape = port_shape(p)
        out[p["name"]] = np.abs(rng.normal(0.2, 0.1)) + 0.01 if shape == () else rng.normal(size=shape)
    return out


def scaled_error(diffs: list[float], sizes: list[float]) -> float:
    """Worst ``diff / max(size, median size)`` of one output over the inputs: relative, except where a
    value cancels to far below the output's usual size, which is measured against that size."""
    d, n = np.array(diffs), np.array(sizes)
    floor = max(float(np.median(n)), 1e-300)
    return float(np.max(d / np.maximum(n, floor)))


def c_vs_casadi(
    model: str, precision: str = "double", n: int = 200, seed: int = 7, mdef: ModelDef | None = None
) -> dict[str, float]:
    """Every function's worst scaled error of the C against CasADi over ``n`` seeded inputs; raises
    :class:`CheckError` above :data:`TOLERANCE`."""
    _fresh(model)
    m, lib = mdef or load_model(model), host_library(model, precision)
    rng = np.random.default_rng(seed)
    errs: dict[str, float] = {}
    for fn_name, meta in lib.manifest["functions"].items():
        fn, cfn = m.function(fn_name), lib.functions[fn_name]
        diffs: dict[str, list[float]] = {o["name"]: [] for o in meta["outputs"]}
        sizes: dict[str, list[float]] = {o["name"]: [] for o in meta["outputs"]}
        for _ in range(n):
            x = draw(m, lib, fn_name, rng)
            got = cfn(**x)
            ref = fn(**{k: np.reshape(v, fn.size_in(fn.index_in(k))) if np.ndim(v) > 0 else v for k, v in x.items()})
            for o in diffs:  # both row-major once raveled (loader rows, numpy C order)
                r = np.array(ref[o]).ravel()
                diffs[o].append(float(np.max(np.abs(np.ravel(got[o]) - r))) if r.size else 0.0)
                sizes[o].append(float(np.max(np.abs(r))) if r.size else 0.0)
        errs[fn_name] = max(scaled_error(diffs[o], sizes[o]) for o in diffs)
        if errs[fn_name] > TOLERANCE[precision]:
            raise CheckError(
                f"{model}.{fn_name} ({precision}): C vs CasADi max relative error {errs[fn_name]:.3e} "
                f"> {TOLERANCE[precision]:.0e}"
            )
    return errs


def sanitizer_fuzz(
    model: str, work: Path, precision: str = "double", iterations: int = 1000, mdef: ModelDef | None = None
) -> int:
    """Run the sanitizer fuzz harness in ``work``; returns the calls made. Raises :class:`CheckError` on
    any sanitizer report or a call count short of every function and step per iteration."""
    _fresh(model)
    m = mdef or load_model(model)
    exe = build_fuzzer(model, work, iterations=iterations, seed=42, precision=precision, mdef=m)
    proc = run_fuzzer(exe)
    if proc.returncode != 0 or "runtime error" in proc.stderr or "AddressSanitizer" in proc.stderr:
        raise CheckError(f"{model} ({precision}): the sanitizer fuzz failed: {proc.stderr.strip()[-300:]}")
    calls = iterations * calls_per_iteration(model, m)
    if f"calls={calls}" not in proc.stdout:
        raise CheckError(f"{model} ({precision}): expected calls={calls} from the fuzz harness, got {proc.stdout!r}")
    found = re.search(r"tick_ok=(\d+) tick_other=(\d+)", proc.stdout)
    if m.target_tick is not None and not (found and int(found[1]) > 0 and int(found[2]) > 0):
        raise CheckError(f"{model} ({precision}): the target tick did not both solve and fall back: {proc.stdout!r}")
    return calls


def cross_compiler() -> str | None:
    """``arm-none-eabi-gcc``'s path, or ``None`` when it is not installed (a test skips, saying why)."""
    try:
        return require("arm-none-eabi-gcc")
    except BuildError:
        return None


def cortex_m4_build(model: str, precision: str = "single") -> Path:
    """The model's Cortex-M4F static library (``build/cortex-m4/<precision>/lib<model>.a``)."""
    _fresh(model)
    try:
        return build_cortex_m4(model, precision)
    except BuildError as exc:
        raise CheckError(f"{model} ({precision}): the Cortex-M4 build failed: {exc}") from None
