"""A straight-line kernel's statements reordered so that fewer values are live at once.

CasADi writes an expression graph's statements in the order it walked the graph: a shared value is
computed where its first reader needed it, and each output is stored where its expression was
finished. In a long kernel many values are then alive at once, more than a processor has registers,
and the compiler spills them to the stack: GCC allocates registers in the order the statements come
and, on x86-64 at its default settings, does not reorder them first to need fewer (on ARM it does,
``-fsched-pressure``, which is why the Cortex-M4's instruction counts barely move).
:func:`schedule_body` keeps every statement as it is and changes only their order and the names of
the locals:

- a statement comes after everything it reads (and a work-array slot or a result keeps the order of
  its writes and reads);
- an order is built one statement at a time: while fewer than a given number of values are live,
  the ready statement that starts the longest chain of latencies left; past it, the one that leaves
  the fewest values live (a store, or a statement that reads the last use of its operands, before
  one that only makes a new value), ties broken by that chain or by CasADi's order;
- a statement that reads no local (an input element, a sine of the hoisted table, a literal) comes
  just before the first statement that reads what it makes;
- of CasADi's order and the candidates (:data:`CANDIDATES`) that need no more loads and stores
  than it, the one that takes the fewest cycles on a model of an out-of-order core
  (:func:`estimated_cycles`: issue width, reorder window, latencies, and the loads and stores a
  register allocator with perfect foresight adds) is kept;
- the locals are then named again, a name reused as soon as its value has been read for the last time.

The operations and their operands are the same, so the results are the same to the bit wherever the
compiler does not contract (the host library); only the kernel's register use changes.
"""

from __future__ import annotations

import heapq
import re
from dataclasses import dataclass, field

#: A local of a kernel: CasADi's work variables (and the second results of the sine-cosine pairs).
_LOCAL = re.compile(r"\ba\d+\b")
#: Memory a kernel writes: a work-array slot (split kernels) or a result element.
_MEMORY = re.compile(r"\bw\[\d+\]|\bres\[\d+\]\[\d+\]")
#: One statement: ``target=expression`` or a call whose results are passed by address.
_ASSIGN = re.compile(r"(?:a\d+|w\[\d+\]|res\[\d+\]\[\d+\])=[^;=]+")
_CALL = re.compile(r"[A-Z0-9_]+_SINCOS\([^;]*\)")


@dataclass
class _Stmt:
    pieces: list[str]  # the text around its locals: pieces[0] + name(values[0]) + pieces[1] + ...
    values: list[int]  # the value at each local occurrence
    defs: list[int] = field(default_factory=list)
    uses: list[int] = field(default_factory=list)  # distinct values read
    after: set[int] = field(default_factory=set)  # statements that must come first (memory order)
    latency: int = 4  # cycles from its operands to its result (:func:`_latency`)


@dataclass
class _Parsed:
    prologue: list[str]
    stmts: list[_Stmt]
    epilogue: list[str]
    n_values: int


def _by_address(text: str, at: int) -> bool:
    """Whether the name at ``text[at:]`` is passed by address (``, &a4``; not ``a3&&a4``)."""
    return at >= 2 and text[at - 1] == "&" and text[at - 2] in " (,"


def _split(line: str) -> list[str] | None:
    """The statements of one line of a kernel's body, or None when it is not of the forms scheduled."""
    if not line.startswith("  ") or not line.endswith(";"):
        return None
    parts = [p.strip() for p in line[:-1].split(";")]
    if not all(_ASSIGN.fullmatch(p) or _CALL.fullmatch(p) for p in parts):
        return None
    return parts


def parse_body(body: list[str], real: str) -> _Parsed | None:
    """One function's body as statements, each with the values it makes and reads and the memory
    order it must keep, after a prologue (its declarations of locals dropped) and before a closing
    ``return 0;``; None when a line is not of the forms understood (``target=expression`` or a
    sine-cosine call, several to a line) or a local is read before it is made."""
    declaration = re.compile(rf"  {re.escape(real)} a\d+(?:, a\d+)*;")
    k = 0
    while k < len(body) and _split(body[k]) is None:  # declarations, (void) casts
        k += 1
    prologue = [ln for ln in body[:k] if not declaration.fullmatch(ln)]
    rest = body[k:]
    epilogue: list[str] = []
    while rest and rest[-1] in ("  return 0;", ""):
        epilogue.insert(0, rest.pop())
    current: dict[str, int] = {}
    n_values = 0
    writer: dict[str, int] = {}
    readers: dict[str, list[int]] = {}
    stmts: list[_Stmt] = []
    for line in rest:
        parts = _split(line)
        if parts is None:
            return None
        for text in parts:
            n = len(stmts)
            s = _Stmt(pieces=[], values=[])
            is_call = _CALL.fullmatch(text) is not None
            pos = 0
            made: list[tuple[str, int]] = []
            for m in _LOCAL.finditer(text):
                name = m.group(0)
                target = (m.start() == 0 and not is_call) or _by_address(text, m.start())
                s.pieces.append(text[pos : m.start()])
                pos = m.end()
                if target:
                    s.values.append(n_values)
                    s.defs.append(n_values)
                    made.append((name, n_values))
                    n_values += 1
                elif name in current:
                    s.values.append(current[name])
                    if current[name] not in s.uses:
                        s.uses.append(current[name])
                else:
                    return None  # read before it is made
            s.pieces.append(text[pos:])
            s.latency = _latency(text)
            written = None
            for m in _MEMORY.finditer(text):
                loc = m.group(0)
                if (m.start() == 0 and not is_call) or _by_address(text, m.start()):
                    written = loc
                    continue
                if loc in writer:  # read after the write before it
                    s.after.add(writer[loc])
                readers.setdefault(loc, []).append(n)
            if written is not None:  # written after the write and the reads before it
                if written in writer:
                    s.after.add(writer[written])
                s.after.update(r for r in readers.get(written, []) if r != n)
                writer[written], readers[written] = n, []
            for name, value in made:
                current[name] = value
            stmts.append(s)
    return _Parsed(prologue, stmts, epilogue, n_values)


def _latency(text: str) -> int:
    """A statement's latency on the modelled core: a sine 20 cycles, a division or root 12, else 4."""
    if "SINCOS" in text or "_SIN(" in text or "_COS(" in text:
        return 20
    if "/" in text or "SQRT" in text:
        return 12
    return 4


@dataclass
class _Graph:
    """What every order of one kernel's statements shares: who makes and who reads each value."""

    stmts: list[_Stmt]
    maker: list[int]  # statement that makes each value
    users: list[list[int]]  # statements that read each value
    floating: list[bool]  # reads no local and orders no memory: placed just before its first reader
    succ: list[list[int]]  # statements that must wait for each one (floating ones excepted)
    waiting: list[int]  # how many statements each one waits for
    height: list[int]  # the longest chain of latencies from each statement to the end

    @classmethod
    def of(cls, stmts: list[_Stmt], n_values: int) -> _Graph:
        n = len(stmts)
        maker = [0] * n_values
        users: list[list[int]] = [[] for _ in range(n_values)]
        for i, s in enumerate(stmts):
            for v in s.defs:
                maker[v] = i
            for v in s.uses:
                users[v].append(i)
        before = set().union(*(s.after for s in stmts))  # what a later write must wait for
        floating = [
            not s.uses and not s.after and i not in before and bool(s.defs) and all(users[v] for v in s.defs)
            for i, s in enumerate(stmts)
        ]
        succ: list[list[int]] = [[] for _ in range(n)]
        waiting = [0] * n
        for i, s in enumerate(stmts):
            preds = {maker[v] for v in s.uses if not floating[maker[v]]} | s.after
            waiting[i] = len(preds)
            for p in preds:
                succ[p].append(i)
        height = [0] * n
        for i in range(n - 1, -1, -1):
            height[i] = stmts[i].latency + max((height[j] for j in succ[i]), default=0)
        return cls(stmts, maker, users, floating, succ, waiting, height)


def _order(g: _Graph, room: int, by_height_too: bool) -> list[int]:
    """One new order (see the module's docstring): while fewer than ``room`` values are live, the
    statement that starts the longest chain of work left; at ``room`` or more, the one that leaves
    the fewest values live, ties broken by the longest chain (``by_height_too``) or CasADi's order.
    A value made by a floating statement counts for nothing (an input or a literal: the compiler
    loads it again rather than keeping it)."""
    stmts, maker, users, floating, height = g.stmts, g.maker, g.users, g.floating, g.height
    n = len(stmts)
    counted = [[v for v in s.uses if not floating[maker[v]]] for s in stmts]
    left = [len(u) for u in users]  # readers not yet placed
    waiting = list(g.waiting)
    placed = [False] * n
    order: list[int] = []
    by_height: list[tuple[int, int]] = []
    by_cost: list[tuple[int, int, int]] = []
    live = 0

    def cost(i: int) -> int:
        return sum(1 for v in stmts[i].defs if left[v] > 0) - sum(1 for v in counted[i] if left[v] == 1)

    def tie(i: int) -> int:
        return -height[i] if by_height_too else i

    for i in range(n):
        if waiting[i] == 0 and not floating[i]:
            heapq.heappush(by_height, (-height[i], i))
            heapq.heappush(by_cost, (cost(i), tie(i), i))
    while True:
        i = -1
        if live < room:
            while by_height and placed[i := heapq.heappop(by_height)[1]]:
                i = -1
        else:
            while by_cost:
                c, _, i = heapq.heappop(by_cost)
                if placed[i]:
                    i = -1
                elif c != cost(i):  # its cost fell since it was pushed
                    heapq.heappush(by_cost, (cost(i), tie(i), i))
                    i = -1
                else:
                    break
        if i < 0:
            break
        for v in stmts[i].uses:
            f = maker[v]
            if floating[f] and not placed[f]:
                placed[f] = True
                order.append(f)
        placed[i] = True
        order.append(i)
        live += sum(1 for v in stmts[i].defs if left[v] > 0 and not floating[i])
        for v in stmts[i].uses:
            left[v] -= 1
            if floating[maker[v]]:
                continue
            if left[v] == 0:
                live -= 1
            elif left[v] == 1:
                for u in users[v]:
                    if not placed[u] and waiting[u] == 0:
                        heapq.heappush(by_cost, (cost(u), tie(u), u))
        for j in g.succ[i]:
            waiting[j] -= 1
            if waiting[j] == 0:
                heapq.heappush(by_height, (-height[j], j))
                heapq.heappush(by_cost, (cost(j), tie(j), j))
    if len(order) < n:  # cannot happen in straight-line code: keep CasADi's order rather than guess
        return list(range(n))
    return order


def _spills(
    stmts: list[_Stmt], order: list[int], n_values: int, registers: int
) -> tuple[list[int], set[tuple[int, int]]]:
    """Where a register allocator with ``registers`` registers and perfect foresight (Belady: the
    value read furthest ahead leaves first) adds loads and stores in ``order``: their number at each
    position, and the ``(position, value)`` reads that load the value first. A value made by a
    statement that reads nothing local is loaded again rather than stored."""
    at: list[list[int]] = [[] for _ in range(n_values)]
    for pos, i in enumerate(order):
        for v in stmts[i].uses:
            at[v].append(pos)
    never = len(order) + 1
    ptr = [0] * n_values
    reloadable = [False] * n_values
    for s in stmts:
        if not s.uses and not s.after:
            for v in s.defs:
                reloadable[v] = True
    held: set[int] = set()
    stored = [False] * n_values
    heap: list[tuple[int, int]] = []
    extra = [0] * len(order)
    loaded: set[tuple[int, int]] = set()

    def next_use(v: int) -> int:
        return at[v][ptr[v]] if ptr[v] < len(at[v]) else never

    def hold(v: int, pos: int) -> None:
        while len(held) >= registers:
            key, w = heapq.heappop(heap)
            if w in held and -key == next_use(w):
                held.discard(w)
                if not stored[w] and not reloadable[w]:
                    stored[w] = True
                    extra[pos] += 1
        held.add(v)
        heapq.heappush(heap, (-next_use(v), v))

    for pos, i in enumerate(order):
        s = stmts[i]
        for v in s.uses:
            if v not in held:
                extra[pos] += 1
                loaded.add((pos, v))
                hold(v, pos)
        for v in s.uses:
            ptr[v] += 1
            if next_use(v) == never:
                held.discard(v)
            else:
                heapq.heappush(heap, (-next_use(v), v))
        for v in s.defs:
            if next_use(v) != never:
                hold(v, pos)
    return extra, loaded


def estimated_cycles(
    stmts: list[_Stmt],
    order: list[int],
    n_values: int,
    core: Core,
    spills: tuple[list[int], set[tuple[int, int]]] | None = None,
) -> float:
    """The cycles ``order`` takes on a model of an out-of-order core: each statement (and each load
    or store the register allocator adds, :func:`_spills`) takes an issue slot (``core.width`` a
    cycle) and an entry of a reorder window of ``core.window`` instructions retired in order; it
    starts once its operands are ready (a reloaded one ``core.load`` cycles later) and takes its
    latency (:func:`_latency`). ``spills``: :func:`_spills` of ``order``, when already known."""
    extra, loaded = spills or _spills(stmts, order, n_values, core.registers)
    ready = [0.0] * n_values
    retired: list[float] = []  # when each instruction slot leaves the window
    issue = last = 0.0
    for pos, i in enumerate(order):
        s = stmts[i]
        slots = 1 + extra[pos]
        for _ in range(slots):
            if len(retired) >= core.window:
                issue = max(issue, retired[len(retired) - core.window])
            issue += 1.0 / core.width
            retired.append(0.0)
        start = issue
        for v in s.uses:
            start = max(start, ready[v] + (core.load if (pos, v) in loaded else 0))
        done = start + s.latency
        for v in s.defs:
            ready[v] = done
        last = max(last, done)
        retired[len(retired) - slots :] = [last] * slots
    return last


@dataclass(frozen=True)
class Core:
    """The core :func:`estimated_cycles` models: registers for the values, instructions issued a
    cycle, the reorder window, a reload's latency. The defaults are a recent x86-64 (AVX-512's 32
    vector registers, four floating-point pipes, a window of a few hundred); the Cortex-M4F's FPU
    also has 32 registers (single precision)."""

    registers: int = 32
    width: int = 4
    window: int = 224
    load: int = 5


#: The orders tried beside CasADi's: (live values below which the longest chain goes first, ties
#: broken by the longest chain rather than CasADi's order).
CANDIDATES = ((0, True), (0, False), (32, False))
#: Kernels of more statements keep CasADi's order: trying the others takes seconds per ten thousand
#: statements, and on every kernel this large we measured (the RNEA derivatives of the 30- and
#: 60-link chains, g1, talos) CasADi's order came out best.
LARGEST = 60_000


def best_order(stmts: list[_Stmt], n_values: int, core: Core | None = None) -> list[int]:
    """Of the given order and each of :data:`CANDIDATES` that needs no more loads and stores than it
    (:func:`_spills`: an in-order core such as the Cortex-M4 pays each of them), the one of the
    fewest estimated cycles (:func:`estimated_cycles`); the given order on a tie."""
    core = core or Core()
    best = list(range(len(stmts)))
    spilled = _spills(stmts, best, n_values, core.registers)
    limit = sum(spilled[0])
    fewest = estimated_cycles(stmts, best, n_values, core, spilled)
    graph = _Graph.of(stmts, n_values)
    for room, by_height in CANDIDATES:
        order = _order(graph, room, by_height)
        spilled = _spills(stmts, order, n_values, core.registers)
        if sum(spilled[0]) > limit:
            continue
        cycles = estimated_cycles(stmts, order, n_values, core, spilled)
        if cycles < fewest:
            best, fewest = order, cycles
    return best


def schedule_body(body: list[str], real: str) -> list[str]:
    """One function's body (the lines between its braces) with its statements reordered and its locals
    renamed (see the module's docstring); unchanged when any line is not of the forms understood."""
    if len(body) > LARGEST:  # (a line holds at most a statement or two)
        return body
    parsed = parse_body(body, real)
    if parsed is None or len(parsed.stmts) < 2:
        return body
    order = best_order(parsed.stmts, parsed.n_values)
    last = [-1] * parsed.n_values
    for pos, i in enumerate(order):
        for v in parsed.stmts[i].uses:
            last[v] = pos
    name: list[str | None] = [None] * parsed.n_values
    free: list[int] = []
    n_names = 0
    lines = []
    for pos, i in enumerate(order):
        s = parsed.stmts[i]
        for v in s.uses:  # read for the last time here: the name is free for what this statement makes
            if last[v] == pos:
                heapq.heappush(free, int(name[v][1:]))  # type: ignore[index]
        for v in s.defs:
            if free:
                k = heapq.heappop(free)
            else:
                k, n_names = n_names, n_names + 1
            name[v] = f"a{k}"
        for v in s.defs:
            if last[v] < pos:  # never read: the name is free again at once
                heapq.heappush(free, int(name[v][1:]))  # type: ignore[index]
        text = s.pieces[0] + "".join(name[v] + p for v, p in zip(s.values, s.pieces[1:], strict=True))  # type: ignore[operator]
        lines.append(f"  {text};")
    names = [f"a{k}" for k in range(n_names)]
    decls = [f"  {real} {', '.join(names[q : q + 12])};" for q in range(0, n_names, 12)]
    k = next((j for j, line in enumerate(parsed.prologue) if not line.startswith("  (void)")), len(parsed.prologue))
    return parsed.prologue[:k] + decls + parsed.prologue[k:] + lines + parsed.epilogue
