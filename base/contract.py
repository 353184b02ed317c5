"""The contracts between Python and C, declared once, as data.

A contract is what both sides must agree on: a status code, a compiled limit, a port (a struct's fields
in memory order), a model's constant, a C function's signature. Each is declared here or by a model
with the types below, and nowhere else:

- :mod:`codegen` renders the declarations into C headers (with the generated-file banner) and writes
  them into the manifest (:func:`header_view`, :func:`status_view`);
- :mod:`runtime` builds its ctypes view from the manifest alone, never from these objects;
- the C that is hand-written (the QP solver, the fixed-rate loop, the biped's tick) includes the
  rendered headers and uses the names, never the numbers.

Standard library only, and no knowledge of any model.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from base.errors import RoughgenError

REAL = "real"
INT = "int"
KINDS = (REAL, INT)
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class DeclarationError(RoughgenError, ValueError):
    """A declaration C could not compile: a bad name, kind or size, or a name used twice."""


def _ident(name: str, what: str) -> None:
    if not _IDENT.match(name):
        raise DeclarationError(f"{what} '{name}' is not a C identifier")


@dataclass(frozen=True)
class Const:
    """A ``#define`` of a header: an integer (a size, a limit, a status) or a real (``real=True``, written
    through the header's literal macro). ``overridable``: a build may define it first (``-DNAME=...``)."""

    name: str
    value: int | float
    comment: str = ""
    overridable: bool = False

    def __post_init__(self) -> None:
        _ident(self.name, "constant")
        if isinstance(self.value, float) and not math.isfinite(self.value):
            raise DeclarationError(f"constant '{self.name}': {self.value} is not finite")

    @property
    def real(self) -> bool:
        return isinstance(self.value, float)


@dataclass(frozen=True)
class Table:
    """A ``static const`` array of reals, for the C to read by name (a limit per joint)."""

    name: str
    values: tuple[float, ...]
    comment: str = ""

    def __post_init__(self) -> None:
        _ident(self.name, "table")
        if not self.values or not all(math.isfinite(v) for v in self.values):
            raise DeclarationError(f"table '{self.name}' must hold at least one value, all finite")


@dataclass(frozen=True)
class Field:
    """One member: ``kind`` is :data:`REAL` or :data:`INT`; ``size`` None for a scalar, else the array length."""

    name: str
    kind: str
    size: int | Const | None = None
    comment: str = ""

    def __post_init__(self) -> None:
        _ident(self.name, "field")
        if self.kind not in KINDS:
            raise DeclarationError(f"field '{self.name}': kind '{self.kind}' is not one of {', '.join(KINDS)}")
        if self.length is not None and self.length < 1:
            raise DeclarationError(f"field '{self.name}': array length {self.length} must be at least 1")

    @property
    def length(self) -> int | None:
        """The array length as a number (None for a scalar)."""
        size = self.size.value if isinstance(self.size, Const) else self.size
        return None if size is None else int(size)


@dataclass(frozen=True)
class CStruct:
    """A ``typedef struct {...} name;`` with its fields in memory order."""

    name: str
    fields: tuple[Field, ...]
    comment: str = ""

    def __post_init__(self) -> None:
        _ident(self.name, "struct")
        if not self.fields:
            raise DeclarationError(f"struct '{self.name}' has no fields (C99 needs one)")
        names = [f.name for f in self.fields]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise DeclarationError(f"struct '{self.name}': field names used twice: {', '.join(twice)}")

    def consts(self) -> list[Const]:
        """The constants the fields' sizes name, in field order, each once."""
        out: list[Const] = []
        for f in self.fields:
            if isinstance(f.size, Const) and f.size not in out:
                out.append(f.size)
        return out


#: The C types a declared function's arguments and result may have, by how ctypes passes them:
#: ``pointer`` (an opaque workspace), ``real*`` (an array of the header's real), ``real`` (one),
#: ``int``, ``size``, ``void``.
C_TYPES = ("pointer", "real*", "real", "int", "size", "void")


@dataclass(frozen=True)
class CFunction:
    """A C function's signature: ``args`` (name, one of :data:`C_TYPES`; ``const`` in front for an input
    array or workspace, as in ``"const real*"``) and its ``result``."""

    name: str
    result: str
    args: tuple[tuple[str, str], ...]
    comment: str = ""

    def __post_init__(self) -> None:
        _ident(self.name, "function")
        for arg, ctype in (*self.args, ("result", self.result)):
            if ctype.removeprefix("const ") not in C_TYPES:
                raise DeclarationError(f"{self.name}: {arg} has type '{ctype}', not one of {', '.join(C_TYPES)}")


@dataclass(frozen=True)
class Status:
    """A status code a C function returns: ``name`` without its prefix (``BAD_INPUT``)."""

    name: str
    value: int
    comment: str = ""
    #: Only a controller step returns it (a plain function never does).
    controllers_only: bool = False

    @property
    def label(self) -> str:
        """How Python names it: ``bad input``."""
        return self.name.lower().replace("_", " ")


@dataclass(frozen=True)
class Header:
    """A header rendered from declarations: its ``file`` name, ``doc`` (the text of its comment), the
    ``includes`` it needs, and what it declares. ``prefix`` names the real type (``<prefix>_real``) and
    the literal macro (``<PREFIX>_LIT``) its reals are written with; ``statuses`` are ``#define``\\ d as
    ``<status_prefix>_<name>``; ``opaque`` names structs the header declares without their fields (their
    ``typedef``, for ``functions`` to take a pointer to)."""

    file: str
    doc: str
    prefix: str
    #: The macro reals are written through (``BIPED_LIT``), or empty: a cast to ``<prefix>_real``.
    literal: str = ""
    includes: tuple[str, ...] = ()
    consts: tuple[Const, ...] = ()
    statuses: tuple[Status, ...] = ()
    status_prefix: str = ""
    structs: tuple[CStruct, ...] = ()
    tables: tuple[Table, ...] = ()
    opaque: tuple[str, ...] = ()
    functions: tuple[CFunction, ...] = ()

    def __post_init__(self) -> None:
        missing = [c.name for s in self.structs for c in s.consts() if c not in self.consts]
        if missing:
            raise DeclarationError(
                f"{self.file}: sizes name constants the header does not define: {', '.join(missing)}"
            )
        names = [c.name for c in self.consts] + [self.status_name(s) for s in self.statuses]
        names += [s.name for s in self.structs] + [t.name for t in self.tables]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise DeclarationError(f"{self.file}: a name is declared twice: {', '.join(twice)}")

    def status_name(self, s: Status) -> str:
        return f"{self.status_prefix}_{s.name}"

    @property
    def guard(self) -> str:
        return re.sub(r"[^A-Za-z0-9]", "_", self.file).upper()


def status_view(statuses: Sequence[Status]) -> dict[str, int]:
    """Statuses as the manifest holds them: label -> code."""
    return {s.label: s.value for s in statuses}


def header_view(h: Header) -> dict:
    """What the manifest holds of a header: every value and layout the Python side reads."""
    return {
        "consts": {c.name: c.value for c in h.consts},
        "statuses": status_view(h.statuses),
        "structs": {s.name: [[f.name, f.kind, f.length] for f in s.fields] for s in h.structs},
        "tables": {t.name: list(t.values) for t in h.tables},
        "functions": {f.name: {"result": f.result, "args": [list(a) for a in f.args]} for f in h.functions},
    }


# ---- the contracts every model shares ---------------------------------------------------------------------

#: What a generated function or controller step returns (``<MODEL>_<name>`` in ``<model>.h``).
MODEL_STATUSES: tuple[Status, ...] = (
    Status("OK", 0),
    Status("BAD_INPUT", 1, "a non-finite step input: safe output written, memory kept"),
    Status("BAD_OUTPUT", 2, "a non-finite step output or next memory: safe output, memory kept"),
    Status("KERNEL_ERROR", 3, "the kernel reported failure (a step also writes its safe output)"),
    Status("BAD_MEMORY", 4, "a non-finite memory value: memory reset to _init, safe output written", True),
)
#: The first code a hand-written tick may use for a status of its own (above every generated one).
FIRST_OWN_STATUS = max(s.value for s in MODEL_STATUSES) + 1

#: The fixed-rate loop (``runtime/c/rg_loop.h``): how many codes it counts one by one.
LOOP_HEADER = Header(
    "rg_loop_contract.h",
    "What the fixed-rate loop counts: the generated code's statuses one by one (see <model>.h), any other\n"
    "code in the last slot.",
    prefix="rg_loop",
    consts=(Const("RG_N_STATUS", len(MODEL_STATUSES), "status codes counted one by one"),),
)


@dataclass(frozen=True)
class RuntimePart:
    """Hand-written C of ``runtime/c/shared`` a model may ship with its generated code: its ``files``
    and the ``header`` rendered beside them."""

    name: str
    files: tuple[str, ...]
    header: Header


QP_STATUSES: tuple[Status, ...] = (
    Status("OK", 0),
    Status("INFEASIBLE", 1, "the constraints cannot all hold"),
    Status("MAX_ITER", 2, "iteration limit reached"),
    Status("NOT_CONVEX", 3, "H is not positive definite"),
    Status("BAD_SIZE", 4, "n or m beyond the compiled limits"),
    Status("NOT_FINITE", 5, "data or result not finite"),
    Status("NUMERICAL", 6, "beyond the working precision: no answer meets the tolerances, none is claimed"),
)
#: A bound at or beyond this magnitude is absent (what a caller writes for "no bound").
QP_INF = 1e20
#: The parts of a solve that a build with a cycle counter times (``RG_QP_CLOCK``, see rg_qp.h), by name
#: and what each holds; ``rg_qp_part_cycles`` reads the last solve's.
QP_PARTS: tuple[tuple[str, str], ...] = (
    ("SETUP", "checks, fixed variables, H's factor, the shift and each row's bounds"),
    ("ROWS", "rows of L^-1 A made"),
    ("START", "the warm (or cold) start: active rows added again, negative multipliers dropped"),
    ("ITER", "the iterations: multipliers, steps, u, the rows' tests, rows added and removed"),
    ("FINISH", "the answer refined and checked in x, and put back in the original variables"),
)
_QP_REALS = (("H", "n x n, lower triangle read"), ("g", "n"), ("A", "m x n"), ("lo", "m"), ("hi", "m"))
RG_QP = RuntimePart(
    "rg_qp",
    ("rg_qp.c", "rg_qp.h"),
    Header(
        "rg_qp_contract.h",
        "The embedded QP solver's compiled limits, statuses and entry points (see rg_qp.h).",
        prefix="rg_qp",
        consts=(
            Const("RG_QP_MAX_N", 64, "variables (a build may lower it for a smaller workspace)", overridable=True),
            Const("RG_QP_MAX_M", 96, "constraint rows", overridable=True),
            Const("RG_QP_INF", QP_INF, "a bound at or beyond this is absent"),
            *(Const(f"RG_QP_PART_{name}", k, what) for k, (name, what) in enumerate(QP_PARTS)),
            Const("RG_QP_N_PARTS", len(QP_PARTS), "parts of a solve timed"),
        ),
        statuses=QP_STATUSES,
        status_prefix="RG_QP",
        opaque=("rg_qp_work",),
        functions=(
            CFunction("rg_qp_work_size", "size", (), "the workspace's size in bytes (for callers that cannot see it)"),
            CFunction("rg_qp_iterations", "int", (("w", "const pointer"),), "iterations of the last solve"),
            CFunction(
                "rg_qp_warm_used",
                "int",
                (("w", "const pointer"),),
                "active rows the last solve kept from its warm start",
            ),
            CFunction(
                "rg_qp_part_cycles",
                "int",
                (("w", "const pointer"), ("part", "int")),
                "the last solve's cycles in part (RG_QP_PART_...) by the build's RG_QP_CLOCK (0 without one)",
            ),
            CFunction("rg_qp_reset", "void", (("w", "pointer"),), "forget any warm start"),
            CFunction(
                "rg_qp_set_proximal",
                "void",
                (("w", "pointer"), ("eps", "real"), ("max_outer", "int")),
                "proximal steps for a singular or ill-conditioned H: eps relative to H's largest diagonal entry "
                "(0: off, the default), max_outer <= 0 chooses 1000; kept across solves and resets",
            ),
            CFunction(
                "rg_qp_solve",
                "int",
                (
                    ("w", "pointer"),
                    ("n", "int"),
                    ("m", "int"),
                    *((name, "const real*") for name, _ in _QP_REALS),
                    ("warm", "int"),
                    ("max_iter", "int"),
                    ("x", "real*"),
                ),
                "solve; x (n) receives the solution, written only when the status is RG_QP_OK; "
                "max_iter <= 0 chooses 4 (n + m)",
            ),
        ),
    ),
)
#: The runtime parts a model may name in ``ModelDef.runtime_parts``.
RUNTIME_PARTS: dict[str, RuntimePart] = {p.name: p for p in (RG_QP,)}
