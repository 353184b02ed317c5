"""ctypes twins of the C structs declared once in Python (:mod:`models.common.cstruct`).

The declaration is read through the small protocol below, not imported: importing anything under
``models`` would load the model registry and CasADi, which the run-time side never does.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence
from typing import Any, Protocol


class FieldDecl(Protocol):
    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...  # "real" or "int"
    @property
    def length(self) -> int | None: ...  # None: a scalar


class StructDecl(Protocol):
    @property
    def name(self) -> str: ...
    @property
    def fields(self) -> Sequence[FieldDecl]: ...


@functools.cache
def struct_type(decl: StructDecl, real: type) -> type[ctypes.Structure]:
    """The ``ctypes.Structure`` of ``decl`` with ``real`` (``c_double`` or ``c_float``) as its real type.

    One type per declaration and real type (``decl`` must be hashable, as the frozen declarations
    are), so a C function whose argument types name it accepts the structs of every caller."""
    if real not in (ctypes.c_double, ctypes.c_float):
        raise TypeError(f"{decl.name}: the real type must be ctypes.c_double or ctypes.c_float, not {real!r}")
    scalars: dict[str, Any] = {"real": real, "int": ctypes.c_int}
    fields: list[tuple[str, Any]] = []
    for f in decl.fields:
        if f.kind not in scalars:
            raise TypeError(f"{decl.name}.{f.name}: unknown kind '{f.kind}' (real or int)")
        t = scalars[f.kind]
        fields.append((f.name, t if f.length is None else t * f.length))
    return type(decl.name, (ctypes.Structure,), {"_fields_": fields})
