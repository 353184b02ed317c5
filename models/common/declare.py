"""A model's declaration checked when it is loaded, before anything is generated from it.

What :func:`check` refuses, each with one line naming the model, the function or controller, the
field and (for a misspelt name) the nearest valid one:

- ``load()`` returning anything but a :class:`~models.common.spec.ModelDef` (:func:`returned`);
- a function, input or output name that is not a C identifier, or is a C keyword (inputs and outputs
  become struct fields); a function or input or output of size zero;
- two functions (plain or controllers') of one name, two controllers of one name, and any name that
  collides with what the code generator writes for another (``<f>_in``, ``<f>_out``; for a
  controller's function also ``<f>_step``, ``<f>_step_in``, ``<f>_step_out``, ``<f>_mem``,
  ``<f>_init``; the model's ``real`` type);
- a controller's ``memory`` entry that is not an input of its function, or whose next value is not an
  output of the same size; ``initial`` that does not give exactly the memory inputs, each with the
  input's size of finite numbers; ``safe_output`` that does not give exactly the step's outputs (those
  that are not a memory's next value), each a finite number.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable

import casadi as ca

from base.errors import RoughgenError
from models.common.spec import Controller, ModelDef

C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
C_KEYWORDS = frozenset(
    [
        "auto",
        "break",
        "case",
        "char",
        "const",
        "continue",
        "default",
        "do",
        "double",
        "else",
        "enum",
        "extern",
        "float",
        "for",
        "goto",
        "if",
        "inline",
        "int",
        "long",
        "register",
        "restrict",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "struct",
        "switch",
        "typedef",
        "union",
        "unsigned",
        "void",
        "volatile",
        "while",
        "_Bool",
        "_Complex",
        "_Imaginary",
    ]
)
#: Suffixes the generator adds to a function's name, and to a controller's function's.
FUNCTION_SUFFIXES = ("", "_in", "_out")
CONTROLLER_SUFFIXES = (*FUNCTION_SUFFIXES, "_step", "_step_in", "_step_out", "_mem", "_init")


class ModelError(RoughgenError, ValueError):
    """A model's declaration that cannot be generated; one line."""


def nearest(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``known``, or ``(known: ...)``."""
    known = list(known)
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
    if close:
        return f" (did you mean '{close[0]}'?)"
    return f" (known: {', '.join(known) or 'none'})"


def returned(folder: str, model: object) -> ModelDef:
    """``model`` if ``load()`` returned a :class:`ModelDef`, else :class:`ModelError`."""
    if not isinstance(model, ModelDef):
        raise ModelError(f"models/{folder}: load() returned {type(model).__name__} {model!r:.60}, not a ModelDef")
    return model


def _identifier(where: str, what: str, name: str) -> None:
    if not isinstance(name, str) or not C_NAME.fullmatch(name):
        raise ModelError(f"{where}: {what} {name!r} is not a C identifier (letters, digits and '_', not first a digit)")
    if name in C_KEYWORDS:
        raise ModelError(f"{where}: {what} '{name}' is a C keyword; rename it")


def _ports(where: str, f: ca.Function) -> None:
    for kind, names, size in (
        ("input", f.name_in(), f.numel_in),
        ("output", f.name_out(), f.numel_out),
    ):
        for i, name in enumerate(names):
            _identifier(where, kind, name)
            if size(i) == 0:
                raise ModelError(f"{where}: {kind} '{name}' has size 0 (a generated array cannot be empty)")


def _controller(model: str, c: Controller) -> None:
    f = c.function
    where = f"model '{model}', controller '{c.name}'"
    ins, outs = list(f.name_in()), list(f.name_out())
    for mem, nxt in c.memory.items():
        if mem not in ins:
            raise ModelError(f"{where}: memory '{mem}' is not an input of its function{nearest(mem, ins)}")
        if nxt not in outs:
            raise ModelError(
                f"{where}: memory '{mem}' -> '{nxt}': '{nxt}' is not an output of its function{nearest(nxt, outs)}"
            )
        if f.numel_in(ins.index(mem)) != f.numel_out(outs.index(nxt)):
            raise ModelError(
                f"{where}: memory '{mem}' ({f.numel_in(ins.index(mem))} values) -> '{nxt}' "
                f"({f.numel_out(outs.index(nxt))} values): the sizes differ"
            )
    if len(set(c.memory.values())) != len(c.memory):
        raise ModelError(f"{where}: memory: two entries take their next value from one output")
    _exactly(where, "initial", c.initial, list(c.memory), "the memory inputs")
    for mem, values in c.initial.items():
        size = f.numel_in(ins.index(mem))
        flat = list(values) if isinstance(values, list | tuple) else [values]
        if len(flat) != size:
            raise ModelError(f"{where}: initial '{mem}' has {len(flat)} values, its input {size}")
        _finite(where, f"initial '{mem}'", flat)
    step_outputs = [o for o in outs if o not in c.memory.values()]
    _exactly(where, "safe_output", c.safe_output, step_outputs, "the step's outputs")
    for name, value in c.safe_output.items():
        _finite(where, f"safe_output '{name}'", [value])


def _exactly(where: str, field: str, given: dict, wanted: list[str], what: str) -> None:
    for key in given:
        if key not in wanted:
            raise ModelError(f"{where}: {field} '{key}' is not one of {what}{nearest(key, wanted)}")
    missing = [k for k in wanted if k not in given]
    if missing:
        raise ModelError(f"{where}: {field} gives no value for {', '.join(map(repr, missing))} (it must give {what})")


def _finite(where: str, what: str, values: list) -> None:
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ModelError(f"{where}: {what} is {v!r}: it must be a finite number")


def check(model: ModelDef) -> ModelDef:
    """``model`` if its declaration can be generated (see the module doc), else :class:`ModelError`."""
    taken: dict[str, str] = {"real": "the model's real type"}
    for f in model.functions:
        where = f"model '{model.name}', function '{f.name()}'"
        _identifier(where, "name", f.name())
        _ports(where, f)
        _claim(taken, where, [f.name() + s for s in FUNCTION_SUFFIXES], f"function '{f.name()}'")
    seen: set[str] = set()
    for c in model.controllers:
        where = f"model '{model.name}', controller '{c.name}'"
        _identifier(where, "name", c.name)
        if c.name in seen:
            raise ModelError(f"{where}: two controllers have this name")
        seen.add(c.name)
        fn = c.function.name()
        _identifier(where, "function name", fn)
        _ports(where, c.function)
        _claim(taken, where, [fn + s for s in CONTROLLER_SUFFIXES], f"controller '{c.name}' (function '{fn}')")
        _controller(model.name, c)
    return model


def _claim(taken: dict[str, str], where: str, names: list[str], owner: str) -> None:
    for name in names:
        if name in taken:
            raise ModelError(f"{where}: generates '{name}', as {taken[name]} does; rename one of them")
    for name in names:
        taken[name] = owner
