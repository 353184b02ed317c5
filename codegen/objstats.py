"""Static figures of built code, the stable ones beside the timings: per generated function, the
floating-point instructions in the code it can reach (its own symbols, the helpers the compiler split
off it, and the library's functions it calls, each once) and its calls into the maths library.

Read from the disassembly (``objdump -d``) of a host library or a target's objects: an instruction
counts when it is floating-point arithmetic (add, subtract, multiply, divide, square root, fused
multiply-add, minimum or maximum; scalar or packed, each instruction once), and a call or a tail
jump to a symbol outside the function is an edge. The sizes of loops are not known here: these are
the instructions in the code, not the instructions run.
"""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from base.proc import BuildError, require

#: x86-64: SSE and AVX arithmetic (``addsd``, ``vmulpd``, ``vfmadd231sd``, ``sqrtsd``, ...).
X86_FP = re.compile(r"^v?(?:(?:add|sub|mul|div|sqrt|min|max)[sp][sd]|f?n?m(?:add|sub)\d{3}[sp][sd])$")
#: Arm VFP: ``vadd.f32``, ``vfma.f32``, ``vsqrt.f32``, ``vnmul.f32``, ...
ARM_FP = re.compile(r"^v(?:add|sub|mul|div|sqrt|fma|fms|fnma|fnms|nmul|mla|mls|nmla|nmls)\.f(?:32|64)$")
#: What a call into the maths library is named (``sin``, ``sincosf``, ``sqrt@plt``).
LIBM = ("sin", "cos", "sincos", "tan", "atan2", "atan", "asin", "acos", "exp", "log", "pow", "sqrt", "fmod")

_SYMBOL = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_INSN = re.compile(r"^\s*[0-9a-f]+:\s+([a-z0-9.]+)\s*(.*)$")
_TARGET = re.compile(r"<([^>+]+)(\+0x[0-9a-f]+)?>")
_RELOC = re.compile(r"^\s*[0-9a-f]+: R_\w+\s+(\S+)")
_CALLS = {"call", "jmp", "bl", "b", "b.w", "blx"}


@dataclass
class Symbol:
    fp: int = 0
    calls: set[str] = field(default_factory=set)


@dataclass(frozen=True)
class Figures:
    """One function's figures: its floating-point instructions, and its maths library calls by name."""

    fp: int
    libm: dict[str, int]


def _base(name: str) -> str:
    """A symbol without its linker and clone suffixes and a relocation's addend: ``sin@plt`` -> ``sin``,
    ``f.constprop.0`` -> ``f``, ``sincos-0x4`` -> ``sincos``."""
    return re.split(r"[@+\-]", name)[0].split(".")[0]


def parse(disassembly: str, fp: re.Pattern[str]) -> tuple[dict[str, Symbol], dict[tuple[str, str], int]]:
    """Per symbol its floating-point instructions and the symbols it calls; and the maths library
    calls by (caller, callee), each call site once. A static function that several objects each
    have under one name (the header's ``<model>_sincos_far``) is read once: its first copy."""
    symbols: dict[str, Symbol] = {}
    libm: dict[tuple[str, str], int] = {}
    current: str | None = None
    copies: set[str] = set()  # the symbols read (by their full name)
    pending: str | None = None  # a call whose target a relocation line names
    for line in disassembly.splitlines():
        m = _SYMBOL.match(line.strip())
        if m:
            current = _base(m.group(1))
            if m.group(1) in copies:  # another object's copy of a static function
                current = None
                continue
            copies.add(m.group(1))
            symbols.setdefault(current, Symbol())
            continue
        if current is None:
            continue
        r = _RELOC.match(line)
        if r and pending is not None:
            target = _base(r.group(1))
            if target != current:
                _edge(symbols[current], libm, current, target)
            pending = None
            continue
        m = _INSN.match(line)
        if not m:
            continue
        op, rest = m.group(1), m.group(2)
        pending = None
        if fp.match(op):
            symbols[current].fp += 1
        elif op in _CALLS:
            t = _TARGET.search(rest)
            if t is None:
                continue
            target = _base(t.group(1))
            if target == current:  # a jump within the function, or a call an object's relocation names
                pending = target
                continue
            _edge(symbols[current], libm, current, target)
    return symbols, libm


def _edge(sym: Symbol, libm: dict[tuple[str, str], int], caller: str, callee: str) -> None:
    bare = callee.removesuffix("f") if callee.removesuffix("f") in LIBM else callee
    if bare in LIBM:
        libm[(caller, bare)] = libm.get((caller, bare), 0) + 1
    else:
        sym.calls.add(callee)


def owned(c_name: str, symbol: str) -> bool:
    """Whether ``symbol`` is the function ``c_name`` or a part the generator or compiler split off it
    (``<c_name>_part3``, ``<c_name>_f0``)."""
    return symbol == c_name or re.fullmatch(re.escape(c_name) + r"_(?:part|f)\d+", symbol) is not None


def figures(symbols: dict[str, Symbol], libm: dict[tuple[str, str], int], c_names: Iterable[str]) -> dict[str, Figures]:
    """Each function's figures over the symbols it owns and those they reach, each counted once."""
    out: dict[str, Figures] = {}
    for c in c_names:
        todo = [s for s in symbols if owned(c, s)]
        seen: set[str] = set()
        while todo:
            s = todo.pop()
            if s in seen or s not in symbols:
                continue
            seen.add(s)
            todo.extend(symbols[s].calls)
        calls: dict[str, int] = {}
        for (caller, callee), k in libm.items():
            if caller in seen:
                calls[callee] = calls.get(callee, 0) + k
        out[c] = Figures(sum(symbols[s].fp for s in seen), calls)
    return out


def disassemble(objdump: str, files: list[Path]) -> str:
    tool = require(objdump)
    proc = subprocess.run([tool, "-dr", "--no-show-raw-insn", *map(str, files)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{objdump} failed: {proc.stderr.strip()[:200]}")
    return proc.stdout


def library_figures(files: list[Path], c_names: Iterable[str], arm: bool = False) -> dict[str, Figures]:
    """The figures of ``c_names`` in ``files`` (a host shared library, or a target's objects)."""
    text = disassemble("arm-none-eabi-objdump" if arm else "objdump", files)
    return figures(*parse(text, ARM_FP if arm else X86_FP), c_names)
