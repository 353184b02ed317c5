"""``roughgen eval``: one function on JSON inputs, through CasADi or the generated C."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from codegen.generate import is_stale


class EvalError(ValueError):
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
    """The ``--inputs`` JSON object: names to numbers or nested lists of finite numbers, strictly."""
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
    from models.registry import load_model

    fn = load_model(model).function(function)
    names = fn.name_in()
    missing = [n for n in names if n not in inputs]
    extra = sorted(set(inputs) - set(names))
    if missing or extra:
        raise ValueError(f"{function}: missing inputs {missing}, unknown inputs {extra}")
    args = []
    for i, n in enumerate(names):
        arr = np.atleast_1d(np.asarray(inputs[n], dtype=float))
        want = fn.size_in(i)
        if arr.ndim == 1:
            arr = arr.reshape(-1, 1)
        if arr.shape != want:
            raise ValueError(f"{function}: input '{n}' has shape {arr.shape}, expected {want}")
        args.append(arr)
    res = fn.call(args)
    return {fn.name_out(i): np.array(r) for i, r in enumerate(res)}


def _c(model: str, function: str, inputs: dict[str, Any], precision: str) -> dict[str, np.ndarray]:
    from runtime.host import host_library

    why = is_stale(model)
    if why is not None:
        raise EvalError(f"generated/{model} is stale ({why}): run `roughgen generate {model}` before --backend c")
    lib = host_library(model, precision)
    if function not in lib.functions:
        raise KeyError(f"model '{model}' has no function '{function}' (known: {', '.join(lib.functions)})")
    return lib.functions[function](**inputs)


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
