"""CasADi function -> the body of one C file: static helpers and kernel, precision-neutral.

CasADi's code generator writes double-precision C with its own export
boilerplate. We keep only the kernel (``casadi_f0`` and what it calls), make
every helper ``static``, and route every floating literal and math call through
the model's precision macros, so one switch (``ROUGHGEN_SINGLE``) gives true
single-precision code. An unknown math call is an error, never a silent double.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

#: C math functions CasADi may emit, mapped to their precision macro suffix.
MATH_FUNCS = [
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sinh",
    "cosh",
    "tanh",
    "asinh",
    "acosh",
    "atanh",
    "exp",
    "log",
    "log10",
    "sqrt",
    "fabs",
    "fmax",
    "fmin",
    "pow",
    "floor",
    "ceil",
    "fmod",
    "copysign",
    "erf",
    "round",
    "trunc",
    "hypot",
]

_COMMENT = re.compile(r"/\*.*?\*/", re.DOTALL)
_FLOAT_LIT = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\.\d+(?:[eE][+-]?\d+)?)(?![\w.])")
_MATH_CALL = re.compile(r"(?<![\w.])(" + "|".join(MATH_FUNCS) + r")\s*\(")
_ANY_CALL = re.compile(r"(?<![\w.])([a-z_][a-z0-9_]*)\s*\(")


class EmitError(RuntimeError):
    """CasADi produced C that roughgen cannot make precision-neutral."""


@dataclass(frozen=True)
class Kernel:
    """The precision-neutral kernel of one function, ready for the file template."""

    code: str
    entry: str  # name of the static kernel function to call


def casadi_c(fn: ca.Function) -> str:
    """Raw CasADi C for ``fn`` (written to a scratch dir: CasADi only writes files)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "k.c"
        cg = ca.CodeGenerator("k.c", {"casadi_real": "casadi_real", "casadi_int": "int", "verbose": False})
        cg.add(fn)
        cg.generate(tmp + "/")
        return path.read_text()


def _between(text: str, start: str, end: str) -> str:
    i = text.find(start)
    j = text.find(end, i + len(start))
    if i < 0 or j < 0:
        raise EmitError(f"unexpected CasADi output: missing '{start.strip()}' ... '{end.strip()}'")
    return text[i + len(start) : j]


def _map_code(code: str, fn) -> str:
    """Apply ``fn`` to the parts of ``code`` outside comments."""
    out, pos = [], 0
    for m in _COMMENT.finditer(code):
        out.append(fn(code[pos : m.start()]))
        out.append(m.group(0))
        pos = m.end()
    out.append(fn(code[pos:]))
    return "".join(out)


def precision_neutral(code: str, macro: str) -> str:
    """Every floating literal and math call outside comments through the model's precision macros
    (``2.5`` -> ``M_LIT(2.5)``, ``sin(`` -> ``M_SIN(``); comments are left as they are."""

    def rewrite(seg: str) -> str:
        seg = _FLOAT_LIT.sub(lambda m: f"{macro}_LIT({m.group(1)})", seg)
        return _MATH_CALL.sub(lambda m: f"{macro}_{m.group(1).upper()}(", seg)

    return _map_code(code, rewrite)


def make_kernel(fn: ca.Function, prefix: str, real: str, macro: str) -> Kernel:
    """Extract and rewrite the kernel of ``fn``.

    Args:
        fn: the function (its C symbol becomes private to the file).
        prefix: prefix for the file's private symbols (``sixtrack_end_points_body_``).
        real: the model's real type (``sixtrack_real``).
        macro: the model's macro prefix (``SIXTRACK``): ``SIXTRACK_LIT(x)``, ``SIXTRACK_SIN(x)``.
    """
    raw = casadi_c(fn)
    renames = dict(re.findall(r"#define (casadi_\w+) CASADI_PREFIX\((\w+)\)", raw))
    helpers = _between(raw, "#endif\n#endif\n", "/* Configuration this file was compiled with */")
    body_start = raw.find("static const casadi_int casadi_s")
    if body_start < 0:
        body_start = raw.find("/* " + fn.name() + ":")
    body_end = raw.find(f"CASADI_SYMBOL_EXPORT int {fn.name()}(")
    if body_start < 0 or body_end < 0:
        raise EmitError(f"unexpected CasADi output for '{fn.name()}': kernel not found")
    body = raw[body_start:body_end]

    # Helpers become static; CasADi's pre-C99 branches go (we require C99).
    helpers = re.sub(r"^(casadi_real|void|casadi_int|int) (casadi_\w+\()", r"static \1 \2", helpers, flags=re.M)
    helpers = re.sub(
        r"/\* Pre-c99 compatibility \*/\n#if __STDC_VERSION__ < 199901L\n.*?#else\n(.*?)#endif\n",
        r"\1",
        helpers,
        flags=re.DOTALL,
    )
    # Drop sparsity tables the kernel does not use (their accessors are not exported).
    for name in re.findall(r"static const casadi_int (casadi_s\d+)\[", body):
        if len(re.findall(rf"\b{name}\b", body)) == 1:
            body = re.sub(rf"static const casadi_int {name}\[[^;]*;\n", "", body)
    # Silence unused kernel parameters (CasADi passes iw/w/mem whether used or not).
    body = re.sub(
        r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
        r"casadi_real\* w, int mem\) \{\n)",
        r"\1  (void)iw; (void)w; (void)mem;\n",
        body,
    )
    code = (helpers.strip() + "\n\n" + body.strip() + "\n").lstrip()

    code = precision_neutral(code, macro)
    for old, new in sorted(renames.items(), key=lambda kv: -len(kv[0])):
        code = re.sub(rf"\b{old}\b", prefix + new, code)
    code = re.sub(r"\bcasadi_real\b", real, code)
    code = re.sub(r"\bcasadi_int\b", "int", code)
    _check_calls(code, fn.name(), prefix, macro)
    return Kernel(code=code, entry=prefix + "f0")


def _check_calls(code: str, name: str, prefix: str, macro: str) -> None:
    """Every call must be to a file-private helper or a precision macro."""
    for seg in _COMMENT.split(code):
        for m in _ANY_CALL.finditer(seg):
            callee = m.group(1)
            if callee.startswith(prefix) or callee in ("if", "for", "while", "return", "sizeof", "switch"):
                continue
            raise EmitError(f"function '{name}': CasADi emitted a call to '{callee}' that has no precision macro")
    if re.search(r"\bdouble\b|\bfloat\b", _COMMENT.sub("", code)):
        raise EmitError(f"function '{name}': generated kernel names a concrete floating type")
