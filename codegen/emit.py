"""CasADi function -> the body of one C file: static helpers and kernel, precision-neutral.

CasADi's code generator writes double-precision C with its own export
boilerplate. We keep only the kernel (``casadi_f0`` and what it calls), make
every helper ``static``, and route every floating literal and math call through
the model's precision macros, so one switch (``ROUGHGEN_SINGLE``) gives true
single-precision code. An unknown math call is an error, never a silent double.
"""

from __future__ import annotations

import heapq
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from base.errors import RoughgenError
from codegen.schedule import schedule_body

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
    "log1p",
    "expm1",
    "remainder",
]

_COMMENT = re.compile(r"/\*.*?\*/", re.DOTALL)
_FLOAT_LIT = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\.\d+(?:[eE][+-]?\d+)?)(?![\w.])")
_MATH_CALL = re.compile(r"(?<![\w.])(" + "|".join(MATH_FUNCS) + r")\s*\(")
_ANY_CALL = re.compile(r"(?<![\w.])([a-z_][a-z0-9_]*)\s*\(")


#: A kernel of more statements than this is emitted in parts (see :func:`split_kernel`); shorter
#: kernels stay as CasADi wrote them.
SPLIT_ABOVE = 4000
#: The statements in a part of a split kernel (each cut falls within half a part of a multiple of it).
PART_STATEMENTS = 1000

_DEF = re.compile(r"  (a\d+)=(.*);")
_STORE = re.compile(r"  (?:if \(res\[\d+\]!=0\) )?res\[\d+\]\[\d+\]=(.*);")  # CasADi's, or without its guard
_WORK_VAR = re.compile(r"\ba\d+\b")
_SINCOS_CALL = re.compile(r"  [A-Z0-9_]+_SINCOS\((?:a\d+|arg\[\d+\]\[\d+\]), &a\d+, &a\d+\);")
#: A kernel's value: a local (``a12``) or, in a split kernel, a work slot (``w[3]``); and its assignment.
_VALUE = r"(?:a\d+|w\[\d+\])"
_ASSIGN = re.compile(rf"  ({_VALUE})=")


class EmitError(RoughgenError, RuntimeError):
    """CasADi produced C that roughgen cannot make precision-neutral."""


@dataclass(frozen=True)
class Kernel:
    """The precision-neutral kernel of one function, ready for the file template."""

    code: str
    entry: str  # name of the static kernel function to call
    work: int  # reals of the work array ``w`` the kernel uses (0: it never touches ``w``)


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


def make_kernel(
    fn: ca.Function, prefix: str, real: str, macro: str, pair: bool = True, schedule: bool = True
) -> Kernel:
    """Extract and rewrite the kernel of ``fn``.

    Args:
        fn: the function (its C symbol becomes private to the file).
        prefix: prefix for the file's private symbols (``sixtrack_end_points_body_``).
        real: the model's real type (``sixtrack_real``).
        macro: the model's macro prefix (``SIXTRACK``): ``SIXTRACK_LIT(x)``, ``SIXTRACK_SIN(x)``.
        pair: each sine and cosine of one value as one ``{MACRO}_SINCOS`` (:func:`pair_sincos`),
            before the statements are ordered and split into parts, and those of the inputs all at
            once in each part (:func:`hoist_sincos`); off, CasADi's statements as they are.
        schedule: the statements in the order of those tried that takes the fewest estimated cycles
            without more loads and stores than CasADi's (:mod:`codegen.schedule`), before the split;
            off, CasADi's order.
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
    code = drop_null_guards(code)
    if pair:
        code = pair_sincos(code, real, macro)
    if schedule:
        code = _each_function(code, lambda body: schedule_body(body, real))
    code, work = split_kernel(code, prefix, real, macro)
    if pair:
        code = hoist_sincos(code, real, macro)
    if not work and re.search(r"\bw\b", re.sub(r"\* w, int mem\)|\(void\)w;", "", code)):
        work = fn.sz_w()  # CasADi's own use of w (an SX kernel keeps its values in locals instead)
    _check_calls(code, fn.name(), prefix, macro)
    return Kernel(code=code, entry=prefix + "f0", work=work)


_RESULT_GUARD = re.compile(r"if \(res\[(\d+)\]!=0\) (?=res\[\1\]\[)")
_ARGUMENT_GUARD = re.compile(r"arg\[(\d+)\]\? (arg\[\1\]\[\d+\]) : 0")


def drop_null_guards(code: str) -> str:
    """Every result stored and every argument read without CasADi's test for a null pointer
    (``if (res[2]!=0) res[2][5]=a7;`` -> ``res[2][5]=a7;``, ``arg[0]? arg[0][3] : 0`` -> ``arg[0][3]``).

    CasADi lets its caller leave out any input or output; roughgen's entry points never do: the
    function's wrapper and the controller's step point every ``arg`` and ``res`` at a port
    (``function.c.jinja``). The tests are then dead, and they are not free: each store's test ends a
    basic block, so a kernel of a thousand stores is a thousand blocks, and GCC schedules and
    allocates registers block by block. Without them the biped's mass matrix and bias forces took 9 %
    less time at the same operations (``bench/fused.py``'s harness, old and new builds alternated).
    """
    return _ARGUMENT_GUARD.sub(r"\2", _RESULT_GUARD.sub("", code))


def _check_calls(code: str, name: str, prefix: str, macro: str) -> None:
    """Every call must be to a file-private helper or a precision macro."""
    for seg in _COMMENT.split(code):
        for m in _ANY_CALL.finditer(seg):
            callee = m.group(1)
            if callee.startswith(prefix) or callee in ("if", "for", "while", "return", "sizeof", "switch"):
                continue
            raise EmitError(
                f"function '{name}': it uses '{callee}', which has no C99 function in both precisions (the "
                f"operations roughgen emits: {', '.join(MATH_FUNCS)} and arithmetic; see the README)"
            )
    if re.search(r"\bdouble\b|\bfloat\b", _COMMENT.sub("", code)):
        raise EmitError(f"function '{name}': generated kernel names a concrete floating type")


def split_kernel(
    code: str, prefix: str, real: str, macro: str, above: int = SPLIT_ABOVE, size: int = PART_STATEMENTS
) -> tuple[str, int]:
    """A straight-line kernel of more than ``above`` statements as a sequence of parts, functions of
    about ``size`` statements each: every cut falls within half a part of where ``size`` would put
    it, where the fewest values are live across it.

    GCC's register allocation and partial redundancy elimination grow faster than linearly with the
    length of one basic block: a 34,000-statement mass matrix takes -O2 the better part of a minute on
    its own. Cut into parts that GCC may not inline back (``{MACRO}_NOINLINE``), each part is a small
    problem. A value computed in one part and read in a later one is kept in the work array ``w``;
    its slot is reused once the last part that reads it is done. Every other value stays a local of
    its part under its name. The statements and their order are the kernel's, so the arithmetic is
    the same, operation for operation.

    Returns the code and the number of work slots it needs (0 when it is left whole: short, or not
    of the plain assign-and-store form this splitter understands).
    """
    head = f"static int {prefix}f0(const {real}** arg, {real}** res, int* iw, {real}* w, int mem) {{\n"
    tail = "\n  return 0;\n}\n"
    start = code.find(head)
    end = code.find(tail, start)
    if start < 0 or end < 0:
        return code, 0
    decl = re.compile(rf"  {re.escape(real)} a\d+(?:, a\d+)*;")
    lines = code[start + len(head) : end + 1].splitlines()
    stmts = [ln for ln in lines if ln != "  (void)iw; (void)w; (void)mem;" and not decl.fullmatch(ln)]
    if len(stmts) <= max(above, size) or any(re.search(r"\b(?:iw|w|mem)\b", ln) for ln in stmts):
        return code, 0
    # Per statement, each work-variable occurrence in order and whether the statement assigns it
    # (``a3=...``, or the results ``&a4, &a5`` of a sine-cosine call).
    parsed: list[list[tuple[str, bool]]] = []
    for ln in stmts:
        m = _DEF.fullmatch(ln) or _STORE.fullmatch(ln) or _SINCOS_CALL.fullmatch(ln)
        if m is None:
            return code, 0
        parsed.append(
            [
                (v.group(0), (v.start() == 2 and m.re is _DEF) or ln[v.start() - 3 : v.start()] == ", &")
                for v in _WORK_VAR.finditer(ln)
            ]
        )

    # Each assignment makes a value; note where it is made and where it is last read.
    made: list[int] = []  # statement that makes each value
    last: list[int] = []  # last statement that reads it
    refs: list[list[int]] = []  # per statement, the value at each work-variable occurrence, in order
    current: dict[str, int] = {}
    for n, occurrences in enumerate(parsed):
        used = []
        for name, assigned in occurrences:
            if assigned:
                used.append(len(made))
                made.append(n)
                last.append(n)
            else:
                used.append(current[name])
                last[current[name]] = n
        for (name, assigned), value in zip(occurrences, used, strict=True):
            if assigned:
                current[name] = value
        refs.append(used)
    # Cut where the fewest values are live (made before the cut, read after it), within half a part
    # of every nominal cut: each of those values must go through memory.
    live = [0] * (len(stmts) + 1)
    for first, final in zip(made, last, strict=True):
        if final > first:  # crosses every cut just before statements first + 1 .. final
            live[first + 1] += 1
            live[final + 1] -= 1
    for n in range(1, len(live)):
        live[n] += live[n - 1]
    cuts = [0]
    while len(stmts) - cuts[-1] > size + size // 2:
        nominal = cuts[-1] + size
        cuts.append(min(range(nominal - size // 2, nominal + size // 2 + 1), key=lambda c: (live[c], abs(c - nominal))))
    cuts.append(len(stmts))
    part_of = [0] * len(stmts)
    for k in range(len(cuts) - 1):
        part_of[cuts[k] : cuts[k + 1]] = [k] * (cuts[k + 1] - cuts[k])
    made = [part_of[n] for n in made]
    last = [part_of[n] for n in last]
    crossing = [v for v in range(len(made)) if last[v] > made[v]]
    if not crossing:
        return code, 0
    # Slots: a value takes the lowest free slot in the part that makes it; a slot is free again
    # once the last part that reads its value is done.
    slot: dict[int, int] = {}
    free: list[int] = []
    busy: list[tuple[int, int]] = []  # heap of (last reader's part, slot)
    n_slots = 0
    for v in crossing:
        while busy and busy[0][0] < made[v]:
            heapq.heappush(free, heapq.heappop(busy)[1])
        if free:
            slot[v] = heapq.heappop(free)
        else:
            slot[v], n_slots = n_slots, n_slots + 1
        heapq.heappush(busy, (last[v], slot[v]))

    out = []
    for k in range(len(cuts) - 1):
        span = slice(cuts[k], cuts[k + 1])
        body = [_with_slots(ln, used, slot) for ln, used in zip(stmts[span], refs[span], strict=True)]
        text = "\n".join(body)
        out.append(
            f"static {macro}_NOINLINE void {prefix}part{k}(const {real}** arg, {real}** res, {real}* restrict w) {{"
        )
        unused = [p for p in ("arg", "res", "w") if not re.search(rf"\b{p}\[", text)]
        if unused:
            out.append("  " + " ".join(f"(void){p};" for p in unused))
        names = sorted(set(_WORK_VAR.findall(text)))  # the part's own values, under CasADi's names
        out += [f"  {real} {', '.join(names[i : i + 12])};" for i in range(0, len(names), 12)]
        out += [text, "}", ""]
    out.append(head.rstrip("\n"))
    out.append("  (void)iw; (void)mem;")
    out += [f"  {prefix}part{k}(arg, res, w);" for k in range(len(cuts) - 1)]
    return code[:start] + "\n".join(out) + code[end:], n_slots


def pair_sincos(code: str, real: str, macro: str) -> str:
    """In each function of ``code``, the sine and the cosine of one value computed by one call,
    ``{MACRO}_SINCOS`` (the header's inline kernel: one argument reduction and two polynomials).

    CasADi writes ``aX={M}_COS(aY);`` and, later, ``aZ={M}_SIN(aY);`` as two statements; GCC merges
    such a pair only sometimes (in the biped's mass matrix, 4 of 12). Where ``aY`` keeps its value
    from the first statement to the second, the first becomes ``{M}_SINCOS(aY, &s, &c)`` with the
    other result in a local of its own (a new ``aN``), and the second reads that local. The values are
    within an ulp or two of the library's (``real.h``).
    """
    trig = re.compile(rf"  ({_VALUE})={macro}_(SIN|COS)\(({_VALUE})\);")

    def rewrite(body: list[str]) -> list[str]:
        n_pairs = 0
        fresh = 1 + max((int(v[1:]) for line in body for v in _WORK_VAR.findall(line)), default=-1)
        for i, line in enumerate(body):
            m = trig.fullmatch(line)
            if m is None or m.group(1) == m.group(3):  # not a trig statement, or it overwrites its argument
                continue
            lhs, kind, arg = m.groups()
            other = "COS" if kind == "SIN" else "SIN"
            for j in range(i + 1, len(body)):
                n = trig.fullmatch(body[j])
                if n is not None and n.group(2) == other and n.group(3) == arg:
                    local = f"a{fresh + n_pairs}"
                    s, c_ = (lhs, local) if kind == "SIN" else (local, lhs)
                    body[i] = f"  {macro}_SINCOS({arg}, &{s}, &{c_});"
                    body[j] = f"  {n.group(1)}={local};"
                    n_pairs += 1
                    break
                a = _ASSIGN.match(body[j])
                if a is not None and a.group(1) == arg:  # the argument changes: no pair
                    break
        names = [f"a{fresh + q}" for q in range(n_pairs)]
        return [f"  {real} {', '.join(names[q : q + 12])};" for q in range(0, n_pairs, 12)] + body

    return _each_function(code, rewrite)


def _each_function(code: str, rewrite: Callable[[list[str]], list[str]]) -> str:
    """``code`` with the body of each function (from its ``static ...{`` line to the closing brace at
    column 0) replaced by ``rewrite(body)``."""
    lines = code.split("\n")
    out: list[str] = []
    k = 0
    while k < len(lines):
        if not (lines[k].startswith("static ") and lines[k].endswith("{")):
            out.append(lines[k])
            k += 1
            continue
        end = lines.index("}", k)
        out += [lines[k], *rewrite(lines[k + 1 : end]), "}"]
        k = end + 1
    return "\n".join(out)


def hoist_sincos(code: str, real: str, macro: str) -> str:
    """In each function of ``code``, the ``{MACRO}_SINCOS`` pairs of input elements (a kernel's joint
    angles) computed together, first, by one ``{MACRO}_SINCOS_N`` over an array, which the compiler
    vectorises; each pair then reads its two values.

    A pair qualifies when its argument ``aY`` holds an input element (``aY=arg[i][j];``,
    not assigned since); reading that element earlier gives the same value. A function with fewer
    than two such pairs is left as it is.
    """
    load = re.compile(rf"  ({_VALUE})=(arg\[\d+\]\[\d+\]);")
    call = re.compile(rf"  {macro}_SINCOS\(({_VALUE}), &([\w\[\]]+), &([\w\[\]]+)\);")
    declaration = re.compile(rf"  (?:{real} [^=]*;|\(void\).*)")

    def rewrite(body: list[str]) -> list[str]:
        holds: dict[str, str] = {}  # variable -> the input element it holds
        found: list[tuple[int, str, str, str]] = []  # (line, element, sine, cosine)
        for i, line in enumerate(body):
            c = call.fullmatch(line)
            if c is not None:
                if c.group(1) in holds:
                    found.append((i, holds[c.group(1)], c.group(2), c.group(3)))
                for name in (c.group(2), c.group(3)):
                    holds.pop(name, None)
                continue
            a = _ASSIGN.match(line)
            if a is None:
                continue
            m = load.fullmatch(line)
            if m is not None:
                holds[m.group(1)] = m.group(2)
            else:
                holds.pop(a.group(1), None)
        if len(found) < 2:
            return body
        elements = sorted(
            dict.fromkeys(e for _, e, _, _ in found), key=lambda e: [int(x) for x in re.findall(r"\d+", e)]
        )
        n = len(elements)
        for i, element, sine, cosine in found:
            slot = elements.index(element)
            body[i] = f"  {sine}=hs[{slot}]; {cosine}=hc[{slot}];"
        body = _drop_unread(body, real, load)
        first = next(i for i, line in enumerate(body) if not declaration.fullmatch(line))
        head = [f"  {real} hx[{n}], hs[{n}], hc[{n}];"]
        head += [f"  hx[{slot}]={element};" for slot, element in enumerate(elements)]
        head.append(f"  {macro}_SINCOS_N(hx, hs, hc, {n});")
        return body[:first] + head + body[first:]

    return _each_function(code, rewrite)


def _drop_unread(body: list[str], real: str, load: re.Pattern[str]) -> list[str]:
    """``body`` without the input loads into locals nothing reads any more (their pairs hoisted), and
    without those locals' declarations (the compiler would warn of both)."""
    text = "\n".join(body)
    gone = set()
    for line in body:
        m = load.fullmatch(line)
        if m is not None and m.group(1).startswith("a") and len(re.findall(rf"\b{m.group(1)}\b", text)) == 2:
            gone.add(m.group(1))  # its declaration and this load: nothing reads it
    out = []
    for line in body:
        m = load.fullmatch(line)
        if m is not None and m.group(1) in gone:
            continue
        if line.startswith(f"  {real} ") and gone:
            names = [n for n in line[len(real) + 3 : -1].split(", ") if n not in gone]
            if not names:
                continue
            line = f"  {real} {', '.join(names)};"
        out.append(line)
    return out


def _with_slots(line: str, values: list[int], slot: dict[int, int]) -> str:
    """``line`` with each work variable whose value crosses parts (``values``: the value at each
    occurrence, in order) written as its slot in ``w``; the others keep their names."""
    occurrence = iter(values)

    def one(m: re.Match) -> str:
        value = next(occurrence)
        return f"w[{slot[value]}]" if value in slot else m.group(0)

    return _WORK_VAR.sub(one, line)
