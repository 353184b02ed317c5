"""A C struct declared once, in Python: its fields in order, rendered here as the C header text.

The run-time side builds the matching ``ctypes.Structure`` from the same declaration
(:func:`runtime.cstruct.struct_type`), so the C and the Python cannot drift apart. A field is a real
(the model's ``<prefix>_real``: double, or float under ``ROUGHGEN_SINGLE``) or an ``int``, a scalar or
an array whose length is a number or a :class:`Const`, a ``#define`` of the same header.
Standard library only: the run-time side may read these declarations without CasADi.
"""

from __future__ import annotations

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
    """An integer ``#define`` of the header, for the C to use by name (an array length, a status)."""

    name: str
    value: int
    comment: str = ""

    def __post_init__(self) -> None:
        _ident(self.name, "constant")

    def c_text(self, width: int = 0) -> str:
        """The ``#define`` line, its comment starting at column ``width`` or after."""
        define = f"#define {self.name} {self.value}"
        return f"{define:<{width}} /* {self.comment} */" if self.comment else define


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
        return self.size.value if isinstance(self.size, Const) else self.size

    def c_decl(self, real: str) -> str:
        """``biped_real tau[BIPED_WBC_NJ]``: the member without its semicolon, ``real`` the C real type."""
        ctype = real if self.kind == REAL else "int"
        if self.size is None:
            return f"{ctype} {self.name}"
        return f"{ctype} {self.name}[{self.size.name if isinstance(self.size, Const) else self.size}]"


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

    def c_text(self, real: str) -> str:
        """The typedef, one member a line, the comments aligned after the members."""
        decls = [f.c_decl(real) + ";" for f in self.fields]
        width = max(len(d) for d in decls)
        lines = [f"/* {self.comment} */"] if self.comment else []
        lines.append("typedef struct {")
        for d, f in zip(decls, self.fields, strict=True):
            lines.append(f"  {d:<{width}} /* {f.comment} */" if f.comment else f"  {d}")
        lines.append(f"}} {self.name};")
        return "\n".join(lines) + "\n"


def render_header(
    file: str, banner: str, real: str, includes: Sequence[str], consts: Sequence[Const], structs: Sequence[CStruct]
) -> str:
    """A whole header: ``banner`` (the text of its opening comment, lines split at newlines), an include
    guard named after ``file``, the includes, the constants and the structs. Every constant a struct's
    size names must be among ``consts``."""
    missing = [c.name for s in structs for c in s.consts() if c not in consts]
    if missing:
        raise DeclarationError(f"{file}: sizes name constants the header does not define: {', '.join(missing)}")
    names = [c.name for c in consts]
    if len(set(names)) != len(names):
        raise DeclarationError(f"{file}: a constant is defined twice in {', '.join(names)}")
    guard = re.sub(r"[^A-Za-z0-9]", "_", file).upper()
    opening = banner.replace("\n", "\n * ")
    parts = [f"/* {opening} */\n#ifndef {guard}\n#define {guard}\n"]
    if includes:
        parts.append("".join(f'#include "{i}"\n' for i in includes))
    if consts:
        width = max(len(f"#define {c.name} {c.value}") for c in consts)
        parts.append("".join(c.c_text(width) + "\n" for c in consts))
    parts.extend(s.c_text(real) for s in structs)
    return "\n".join(parts) + f"\n#endif /* {guard} */\n"
