"""The embedded QP solver (``runtime/c/shared/rg_qp.c``) built for the host and called from numpy."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from codegen.build import precision_flags, require, run
from codegen.targets import host

SHARED = Path(__file__).resolve().parent / "c" / "shared"
STATUS = {0: "ok", 1: "infeasible", 2: "iteration limit", 3: "not convex", 4: "bad size", 5: "not finite"}


def build_solver(out_dir: Path, precision: str = "double") -> Path:
    """A shared library of the solver alone, strict flags."""
    lib = out_dir / f"librg_qp_{precision}.so"
    run(
        [
            require(host.CC),
            *host.CFLAGS,
            *precision_flags(precision),
            str(SHARED / "rg_qp.c"),
            "-o",
            str(lib),
            *host.LDFLAGS,
        ]
    )
    return lib


class QPSolver:
    """``solve(H, g, A, lo, hi)`` through the C solver, with its warm-start workspace kept between calls."""

    INFEASIBLE, MAX_ITER, NOT_CONVEX, BAD_SIZE, NOT_FINITE = 1, 2, 3, 4, 5

    def __init__(self, lib: Path, precision: str = "double") -> None:
        self.precision = precision
        self.real = np.float32 if precision == "single" else np.float64
        self._lib = ctypes.CDLL(str(lib))
        ptr = ctypes.POINTER(ctypes.c_float if precision == "single" else ctypes.c_double)
        self._ptr = ptr
        self._lib.rg_qp_solve.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, *[ptr] * 5, ctypes.c_int]
        self._lib.rg_qp_solve.argtypes += [ctypes.c_int, ptr]
        self._lib.rg_qp_solve.restype = ctypes.c_int
        self._lib.rg_qp_work_size.restype = ctypes.c_ulong
        self._work = ctypes.create_string_buffer(self._lib.rg_qp_work_size())
        self._lib.rg_qp_reset(self._work)

    def _ints(self) -> tuple[int, int]:
        return self._lib.rg_qp_iterations(self._work), self._lib.rg_qp_warm_used(self._work)

    def warm_used(self) -> bool:
        return bool(self._ints()[1])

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
        n, m = int(np.size(g)), int(np.size(lo))
        arrays = [np.ascontiguousarray(a, dtype=self.real) for a in (H, g, A, lo, hi)]
        x = np.array(x_init if x_init is not None else np.zeros(n), dtype=self.real)
        ptrs = [a.ctypes.data_as(self._ptr) for a in arrays]
        status = self._lib.rg_qp_solve(self._work, n, m, *ptrs, int(warm), 0, x.ctypes.data_as(self._ptr))
        return int(status), x.astype(np.float64), self._ints()[0]
