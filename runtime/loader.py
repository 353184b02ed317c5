"""Load a compiled model library from its manifest and call it with numpy arrays.

The manifest gives every function's ports (names, shapes); from it we declare
the ctypes structures and argument types once. Inputs are checked against the
declared shapes and a wrong one raises :class:`ShapeError` naming the port.
"""

from __future__ import annotations

import ctypes
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from base.errors import RoughgenError
from runtime.cstruct import from_manifest, struct_type


class ShapeError(RoughgenError, ValueError):
    """An input array does not have the shape the manifest declares."""


class LoadError(RoughgenError, RuntimeError):
    """The library or manifest is missing, or they do not match."""


class CallError(RoughgenError, RuntimeError):
    """A generated function returned a status other than ok (named as the manifest names it)."""


def _struct(name: str, ports: list[dict], real: type) -> type[ctypes.Structure]:
    fields = [(p["name"], real * (p["shape"][0] * p["shape"][1])) for p in ports]
    return type(name, (ctypes.Structure,), {"_fields_": fields})


def port_shape(p: dict) -> tuple[int, ...]:
    """The numpy shape of a manifest port: () scalar, (n,) vector, (r, c) matrix."""
    r, c = p["shape"]
    return (r, c) if r > 1 and c > 1 else (() if r * c == 1 else (r * c,))


class Function:
    """One generated function: ``f(theta=...) -> {"p": array}``."""

    def __init__(self, lib: ctypes.CDLL, meta: dict, real: type, dtype: type, statuses: dict[int, str]) -> None:
        self.name = meta["c_name"]
        self.statuses = statuses
        self.inputs = meta["inputs"]
        self.outputs = meta["outputs"]
        self._dtype = dtype
        self.In = _struct(self.name + "_in", self.inputs, real)
        self.Out = _struct(self.name + "_out", self.outputs, real)
        self._fn = getattr(lib, self.name)
        self._fn.argtypes = [ctypes.POINTER(self.In), ctypes.POINTER(self.Out)]
        self._fn.restype = ctypes.c_int

    def pack(self, struct: ctypes.Structure, ports: list[dict], values: Mapping[str, Any]) -> None:
        missing = [p["name"] for p in ports if p["name"] not in values]
        extra = set(values) - {p["name"] for p in ports}
        if missing or extra:
            raise ShapeError(f"{self.name}: missing inputs {missing}, unknown inputs {sorted(extra)}")
        for p in ports:
            arr = np.asarray(values[p["name"]], dtype=float)
            want = port_shape(p)
            # Vectors and scalars may come as columns or rows ([[1], [2]], [[1, 2]]); matrices must match.
            if arr.shape != want and not (len(want) <= 1 and arr.size == math.prod(want) and np.squeeze(arr).ndim <= 1):
                raise ShapeError(f"{self.name}: input '{p['name']}' has shape {arr.shape}, expected {want}")
            getattr(struct, p["name"])[:] = arr.ravel().astype(self._dtype, copy=False).tolist()

    @staticmethod
    def unpack(struct: ctypes.Structure, ports: list[dict]) -> dict[str, np.ndarray]:
        out = {}
        for p in ports:
            arr = np.array(getattr(struct, p["name"])[:], dtype=float)
            out[p["name"]] = arr.reshape(port_shape(p)) if port_shape(p) else arr[0]
        return out

    def __call__(self, **values: Any) -> dict[str, np.ndarray]:
        cin, cout = self.In(), self.Out()
        self.pack(cin, self.inputs, values)
        status = self._fn(ctypes.byref(cin), ctypes.byref(cout))
        if status != 0:
            raise CallError(f"{self.name} returned status {status} ({self.statuses.get(status, '?')})")
        return self.unpack(cout, self.outputs)


class Controller:
    """A controller with its persistent memory: ``status, out = c.step(**inputs)``."""

    def __init__(self, lib: ctypes.CDLL, fn: Function, meta: dict, real: type) -> None:
        mem_in = set(meta["memory"])
        mem_out = set(meta["memory"].values())
        self.fn = fn
        self.inputs = [p for p in fn.inputs if p["name"] not in mem_in]
        self.outputs = [p for p in fn.outputs if p["name"] not in mem_out]
        self.memory_ports = [p for p in fn.inputs if p["name"] in mem_in]
        base = meta["c_step"][: -len("_step")]
        self.Mem = _struct(base + "_mem", self.memory_ports, real)
        self.In = _struct(base + "_step_in", self.inputs, real)
        self.Out = _struct(base + "_step_out", self.outputs, real)
        self._step = getattr(lib, meta["c_step"])
        self._step.argtypes = [ctypes.POINTER(self.Mem), ctypes.POINTER(self.In), ctypes.POINTER(self.Out)]
        self._step.restype = ctypes.c_int
        self._init = getattr(lib, base + "_init")
        self._init.argtypes = [ctypes.POINTER(self.Mem)]
        self._init.restype = None
        self.mem = self.Mem()
        self.reset()

    def reset(self) -> None:
        self._init(ctypes.byref(self.mem))

    def memory(self) -> dict[str, np.ndarray]:
        return Function.unpack(self.mem, self.memory_ports)

    def set_memory(self, **values: Any) -> None:
        """Overwrite some memory ports (a restored state, or a corrupted one in a test)."""
        self.fn.pack(self.mem, [p for p in self.memory_ports if p["name"] in values], values)

    def step(self, **values: Any) -> tuple[int, dict[str, np.ndarray]]:
        cin, cout = self.In(), self.Out()
        self.fn.pack(cin, self.inputs, values)
        status = self._step(ctypes.byref(self.mem), ctypes.byref(cin), ctypes.byref(cout))
        return status, Function.unpack(cout, self.outputs)


class Library:
    """A compiled model: ``lib.functions[name]`` and ``lib.controllers[name]``."""

    def __init__(self, lib_path: Path, manifest_path: Path, precision: str = "double") -> None:
        if not manifest_path.is_file():
            raise LoadError(f"no manifest at {manifest_path}: run `roughgen generate`")
        if not lib_path.is_file():
            raise LoadError(f"no library at {lib_path}: run `roughgen build`")
        self.manifest = json.loads(manifest_path.read_text())
        real, dtype = (ctypes.c_float, np.float32) if precision == "single" else (ctypes.c_double, np.float64)
        self.real: type = real  # the C real of the build, for structs declared beside the manifest's
        self._lib = ctypes.CDLL(str(lib_path))
        contract = self.manifest.get("contract")
        if not isinstance(contract, dict):
            raise LoadError(f"{manifest_path} declares no contract (an older roughgen's): run `roughgen generate`")
        #: The generated code's status codes by value, as the manifest names them.
        self.statuses: dict[int, str] = {int(v): k for k, v in contract["statuses"].items()}
        self._headers: dict[str, dict] = contract["headers"]
        self.functions = {
            n: Function(self._lib, m, real, dtype, self.statuses) for n, m in self.manifest["functions"].items()
        }
        self.controllers = {
            n: Controller(self._lib, self.functions[m["function"]], m, real)
            for n, m in self.manifest["controllers"].items()
        }

    def symbol(self, name: str) -> Any:
        """A C function of the library by name (hand-written C shipped with the model, for instance)."""
        try:
            return getattr(self._lib, name)
        except AttributeError:
            raise LoadError(f"the library has no symbol '{name}'") from None

    def status(self, label: str) -> int:
        """A status code of the generated code by its name in the manifest (``"bad input"``)."""
        codes = {v: k for k, v in self.statuses.items()}
        if label not in codes:
            raise LoadError(f"the manifest declares no status '{label}' (declared: {', '.join(codes)})")
        return codes[label]

    def _declared(self, kind: str, name: str) -> Any:
        for h in self._headers.values():
            if name in h[kind]:
                return h[kind][name]
        raise LoadError(f"no header of the manifest declares the {kind[:-1]} '{name}'")

    def const(self, name: str) -> int | float:
        """A constant a header of the model declares (``BIPED_WBC_FALLBACK``), from the manifest."""
        value: int | float = self._declared("consts", name)
        return value

    def struct(self, name: str) -> type[ctypes.Structure]:
        """The ctypes type of a struct a header of the model declares, with this build's real type."""
        return struct_type(from_manifest(name, self._declared("structs", name)), self.real)
