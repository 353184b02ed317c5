"""``roughgen eval``: one function on JSON inputs, through CasADi or the generated C."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from base.errors import RoughgenError, UnknownNameError
from codegen.generate import is_stale


class EvalError(RoughgenError, ValueError):
    """Inputs that are not strict JSON numbers, or a generated library that is stale; one line."""


def _no_constant(name: str) -> Any:
    raise EvalError(f"--inputs: {name} is not JSON (give finite numbers only)")


def _check_numbers(name: str, value: Any, index: tuple[int, ...] = ()) -> None:
    """Every leaf of ``value`` is a JSON number (not a boolean, a string or null), else one line."""
    if isinstance(value, list):
        if not value:
            raise EvalError(f"--inputs: '{name}'{list(index) if index else ''} is an empty list")
        for k, v in enumerate(value):
            _check_numbers(name, v, (*index, k))
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        at = f" at index {list(index)}" if index else ""
        raise EvalError(f"--inputs: '{name}'{at} is {json.dumps(value)}, not a finite number")


def parse_inputs(text: str) -> dict[str, Any]:
    """The ``--inputs`` JSON object (or ``@FILE``: the object in that file): names to numbers or nested
    lists of finite numbers, strictly."""
    if text.startswith("@"):
        try:
            text = Path(text[1:]).read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise EvalError(f"--inputs {text}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        inputs = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise EvalError(f"--inputs is not valid JSON: {exc}") from None
    if not isinstance(inputs, dict):
        raise EvalError("--inputs must be a JSON object of input names to numbers or (nested) lists")
    for name, value in inputs.items():
        _check_numbers(name, value)
    return inputs


def _casadi(model: str, function: str, inputs: dict[str, Any]) -> dict[str, np.ndarray]:
    from codegen.registry import load_model

    fn = load_model(model).function(function)
    names = fn.name_in()
    _names(function, list(names), inputs)
    args = []
    for i, n in enumerate(names):
        arr = _shaped(function, n, inputs[n], fn.size_in(i))
        args.append(arr.reshape(-1, 1) if arr.ndim == 1 else arr)
    res = fn.call(args)
    return {fn.name_out(i): np.array(r) for i, r in enumerate(res)}


def _names(function: str, names: list[str], inputs: dict[str, Any]) -> None:
    missing = [n for n in names if n not in inputs]
    extra = sorted(set(inputs) - set(names))
    if missing or extra:
        raise EvalError(f"--inputs: {function} takes {', '.join(names)}: missing {missing}, unknown {extra}")


def _shaped(function: str, name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    """``value`` as an input of ``shape`` (rows, columns): a scalar, a vector, nested rows, or a matrix's
    entries flat in row-major order; else one line."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    rows, cols = shape
    if arr.ndim == 1 and arr.size == rows * cols:
        return arr.reshape(rows, cols) if min(rows, cols) > 1 else arr
    if arr.shape == (rows, cols) or (min(rows, cols) == 1 and arr.size == rows * cols):
        return arr
    want = (
        f"{rows * cols} numbers"
        if min(rows, cols) == 1
        else f"{rows} rows of {cols} (or {rows * cols} numbers, row-major)"
    )
    raise EvalError(f"--inputs: {function}'s input '{name}' has shape {list(arr.shape)}, expected {want}")


def _c(model: str, function: str, inputs: dict[str, Any], precision: str) -> dict[str, np.ndarray]:
    from runtime.host import host_library

    why = is_stale(model)
    if why is not None:
        raise EvalError(f"generated/{model} is stale ({why}): run `roughgen generate {model}` before --backend c")
    lib = host_library(model, precision)
    if function not in lib.functions:
        raise UnknownNameError(f"model '{model}' has no function '{function}' (known: {', '.join(lib.functions)})")
    ports = lib.manifest["functions"][function]["inputs"]
    _names(function, [p["name"] for p in ports], inputs)
    shaped = {p["name"]: _shaped(function, p["name"], inputs[p["name"]], tuple(p["shape"])) for p in ports}
    return lib.functions[function](**shaped)


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _nested(a: np.ndarray) -> Any:
    """Scalar -> float, vector -> list, matrix -> row-major nested lists; non-finite values -> ``None``."""
    a = np.asarray(a, dtype=float)
    if a.size == 1:
        return _finite_or_none(float(a.ravel()[0]))
    rows = a.ravel() if a.ndim == 2 and min(a.shape) == 1 else a
    return np.vectorize(_finite_or_none, otypes=[object])(rows).tolist()


def non_finite(outputs: dict[str, Any]) -> list[str]:
    """The outputs (of :func:`evaluate`) holding a non-finite value (written as ``null``)."""

    def has_none(v: Any) -> bool:
        return v is None or (isinstance(v, list) and any(has_none(x) for x in v))

    return [k for k, v in outputs.items() if has_none(v)]


def evaluate(
    model: str, function: str, inputs: dict[str, Any], backend: str = "casadi", precision: str = "double"
) -> dict[str, Any]:
    """Outputs as nested lists (matrices row-major), keyed by output name."""
    res = _casadi(model, function, inputs) if backend == "casadi" else _c(model, function, inputs, precision)
    return {k: _nested(v) for k, v in res.items()}
