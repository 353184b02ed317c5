"""The embedded QP solver (``runtime/c/shared/rg_qp.c``) built for the host and called from numpy.

The solver's contract (limits, statuses, entry points) is rendered beside the library with its
manifest, ``rg_qp.json``; the ctypes view below is built from that manifest alone.
"""

from __future__ import annotations

import ctypes
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from base.contract import RG_QP, header_view
from base.paths import runtime_c_dir
from codegen.build import precision_flags, require, run
from codegen.contract_c import write_header
from codegen.targets import host

MANIFEST = "rg_qp.json"


def write_contract(out_dir: Path) -> Path:
    """The solver's contract header and its manifest in ``out_dir`` (what a build of ``rg_qp.c`` includes
    with ``-I out_dir``); returns ``out_dir``."""
    write_header(out_dir, RG_QP.header)
    (out_dir / MANIFEST).write_text(json.dumps(header_view(RG_QP.header), indent=2, sort_keys=True) + "\n")
    return out_dir


def build_solver(out_dir: Path, precision: str = "double", max_n: int | None = None, max_m: int | None = None) -> Path:
    """A shared library of the solver alone, strict flags, its contract header and manifest beside it;
    ``max_n``/``max_m`` set its compiled limits (``RG_QP_MAX_N``/``RG_QP_MAX_M``) for larger problems."""
    write_contract(out_dir)
    limits = {"RG_QP_MAX_N": max_n, "RG_QP_MAX_M": max_m}
    defines = [f"-D{k}={v}" for k, v in limits.items() if v is not None]
    tag = "" if not defines else f"_{max_n or 'n'}x{max_m or 'm'}"
    lib = out_dir / f"librg_qp_{precision}{tag}.so"
    lib.with_suffix(".json").write_text(json.dumps(_with_limits(out_dir, limits), indent=2, sort_keys=True) + "\n")
    src = runtime_c_dir() / "shared" / "rg_qp.c"
    cmd = [require(host.CC), *host.CFLAGS, *precision_flags(precision), *defines, f"-I{out_dir}", str(src)]
    cmd += ["-o", str(lib)]
    run([*cmd, *host.LDFLAGS])
    return lib


def _with_limits(out_dir: Path, limits: dict[str, int | None]) -> dict:
    view = json.loads((out_dir / MANIFEST).read_text())
    for k, v in limits.items():
        if v is not None:
            view["consts"][k] = v
    return view


def _ctype(ctype: str, real: type) -> type | None:
    bare = ctype.removeprefix("const ")
    types: dict[str, type | None] = {
        "pointer": ctypes.c_void_p,
        "real*": ctypes.POINTER(real),
        "real": real,
        "int": ctypes.c_int,
        "size": ctypes.c_ulong,
        "void": None,
    }
    return types[bare]


@dataclass(frozen=True)
class Prepared:
    """A problem's arrays as the C solver reads them (``x`` receives the solution) and their pointers."""

    arrays: list[np.ndarray]
    x: np.ndarray
    pointers: list[Any]


class QPSolver:
    """``solve(H, g, A, lo, hi)`` through the C solver, with its warm-start workspace kept between calls.

    Its status codes are attributes named as the manifest names them (``solver.INFEASIBLE``) and
    ``solver.statuses`` maps each code to its label."""

    def __init__(self, lib: Path, precision: str = "double") -> None:
        self.precision = precision
        self.real = np.float32 if precision == "single" else np.float64
        own = lib.with_suffix(".json")  # the build's own limits, else the folder's contract
        contract = json.loads((own if own.exists() else lib.parent / MANIFEST).read_text())
        self.statuses: dict[int, str] = {int(v): k for k, v in contract["statuses"].items()}
        for code, label in self.statuses.items():
            setattr(self, label.upper().replace(" ", "_"), code)
        self.limits = {k: v for k, v in contract["consts"].items()}
        self._lib = ctypes.CDLL(str(lib))
        c_real = ctypes.c_float if precision == "single" else ctypes.c_double
        self._ptr = ctypes.POINTER(c_real)
        for name, sig in contract["functions"].items():
            fn = getattr(self._lib, name)
            fn.argtypes = [_ctype(t, c_real) for _, t in sig["args"]]
            fn.restype = _ctype(sig["result"], c_real)
        self._work = ctypes.create_string_buffer(self._lib.rg_qp_work_size())
        self._lib.rg_qp_reset(self._work)

    def _ints(self) -> tuple[int, int]:
        return self._lib.rg_qp_iterations(self._work), self._lib.rg_qp_warm_used(self._work)

    def warm_used(self) -> int:
        """Active rows the last solve kept from its warm start (0: it started cold)."""
        return self._ints()[1]

    def part_cycles(self) -> dict[str, int]:
        """The last solve's cycles per part (``setup``, ``rows``, ...: the contract's ``RG_QP_PART_...``), by
        the build's clock; all 0 in a build without one (as this package's own builds are)."""
        prefix = "RG_QP_PART_"
        parts = sorted((v, k.removeprefix(prefix).lower()) for k, v in self.limits.items() if k.startswith(prefix))
        return {name: int(self._lib.rg_qp_part_cycles(self._work, code)) for code, name in parts}

    def set_proximal(self, eps: float, max_outer: int = 0) -> None:
        """Proximal steps for a singular or ill-conditioned H (eps relative to H's largest diagonal
        entry; 0 turns them off)."""
        self._lib.rg_qp_set_proximal(self._work, eps, max_outer)

    def reset(self) -> None:
        """Forget the warm start."""
        self._lib.rg_qp_reset(self._work)

    def prepare(self, H, g, A, lo, hi, x_init: np.ndarray | None = None) -> Prepared:
        """The problem's arrays in the solver's precision and their pointers, for :meth:`solve_prepared`
        (a caller that times the solver alone converts outside its timing)."""
        arrays = [np.ascontiguousarray(a, dtype=self.real) for a in (H, g, A, lo, hi)]
        x = np.array(x_init if x_init is not None else np.zeros(arrays[1].size), dtype=self.real)
        return Prepared(arrays, x, [a.ctypes.data_as(self._ptr) for a in (*arrays, x)])

    def solve_prepared(self, p: Prepared, warm: bool = True) -> int:
        """The C call alone on prepared data: its status; the solution is in ``p.x``."""
        n, m = p.arrays[1].size, p.arrays[3].size
        return int(self._lib.rg_qp_solve(self._work, n, m, *p.pointers[:5], int(warm), 0, p.pointers[5]))

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        A: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        warm: bool = True,
        x_init: np.ndarray | None = None,
    ) -> tuple[int, np.ndarray, int]:
        """(status, x, iterations); x is ``x_init`` (zeros) unless the status is ok."""
        p = self.prepare(H, g, A, lo, hi, x_init)
        status = self.solve_prepared(p, warm)
        return status, p.x.astype(np.float64), self._ints()[0]
