"""ctypes twins of the C structs declared once in Python (:mod:`base.contract`), read from a manifest.

The manifest holds each header's structs as ``[[field, kind, length], ...]`` (:func:`base.contract.header_view`);
:func:`from_manifest` turns one into a declaration this module builds the ``ctypes.Structure`` of.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence
from dataclasses import dataclass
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


@dataclass(frozen=True)
class FieldView:
    name: str
    kind: str
    length: int | None


@dataclass(frozen=True)
class StructView:
    """A struct as a manifest declares it."""

    name: str
    fields: tuple[FieldView, ...]


def from_manifest(name: str, fields: Sequence[Sequence[Any]]) -> StructView:
    """The struct ``name`` from its manifest entry (``[[field, kind, length or null], ...]``)."""
    return StructView(name, tuple(FieldView(str(f), str(k), None if n is None else int(n)) for f, k, n in fields))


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
