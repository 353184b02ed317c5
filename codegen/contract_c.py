"""The contracts of :mod:`base.contract` as C: headers rendered through ``contract.h.jinja``.

The manifest holds the same declarations (:func:`base.contract.header_view`), which is where the
Python side reads them from.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import jinja2

from base.contract import CFunction, Const, Field, Header
from codegen.render import environment
from codegen.versions import tools

TEMPLATE = "contract.h.jinja"


def c_real(value: float, h: Header) -> str:
    """A real literal of ``h``: through its literal macro (``BIPED_LIT(0.5)``), else a cast."""
    text = repr(float(value))
    return f"{h.literal}({text})" if h.literal else f"(({h.prefix}_real){text})"


def c_define(c: Const, h: Header) -> str:
    return f"#define {c.name} {c_real(c.value, h) if c.real else c.value}"


def const_block(h: Header) -> str:
    """The constants' defines, their comments in one column; an overridable one inside ``#ifndef``."""
    rows = [(c_define(c, h), c.comment) for c in h.consts]
    width = max((len(code) for code, comment in rows if comment), default=0)
    out = []
    for c, (code, comment) in zip(h.consts, rows, strict=True):
        line = f"{code:<{width}} /* {comment} */" if comment else code
        out.append(f"#ifndef {c.name}\n{line}\n#endif\n" if c.overridable else line + "\n")
    return "".join(out)


def status_rows(h: Header) -> list[tuple[str, str]]:
    return [(f"#define {h.status_name(s)} {s.value}", s.comment) for s in h.statuses]


def c_type(ctype: str, h: Header) -> str:
    const = "const " if ctype.startswith("const ") else ""
    bare = ctype.removeprefix("const ")
    if bare == "pointer":
        if len(h.opaque) != 1:
            raise ValueError(f"{h.file}: a pointer argument needs exactly one opaque struct, has {h.opaque}")
        return f"{const}{h.opaque[0]} *"
    return {
        "real*": f"{const}{h.prefix}_real *",
        "real": f"{h.prefix}_real",
        "int": "int",
        "size": "unsigned long",
        "void": "void",
    }[bare]


def c_prototype(f: CFunction, h: Header) -> str:
    args = ", ".join(f"{c_type(t, h)}{'' if c_type(t, h).endswith('*') else ' '}{n}" for n, t in f.args)
    result = c_type(f.result, h)
    return f"{result}{'' if result.endswith('*') else ' '}{f.name}({args or 'void'})"


def c_member(f: Field, h: Header) -> str:
    ctype = f"{h.prefix}_real" if f.kind == "real" else "int"
    if f.size is None:
        return f"{ctype} {f.name};"
    return f"{ctype} {f.name}[{f.size.name if isinstance(f.size, Const) else f.size}];"


@cache
def _template() -> jinja2.Template:
    env = environment().overlay()
    env.filters.update(
        c_real=c_real,
        c_define=c_define,
        const_block=const_block,
        status_rows=status_rows,
        c_prototype=c_prototype,
        c_member=c_member,
        zip=lambda a, b: list(zip(a, b, strict=True)),
    )
    return env.get_template(TEMPLATE)


def render_header(h: Header, source: str) -> str:
    """The header's C text; ``source`` says where the declaration lives (``model 'biped'``)."""
    return _template().render(h=h, source=source, tools=tools())


def write_header(folder: Path, h: Header, source: str = "base/contract.py") -> Path:
    """``h`` rendered into ``folder`` (made if missing), for a build outside ``generated/`` that includes
    it (``-I folder``); returns ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / h.file).write_text(render_header(h, source))
    return folder
