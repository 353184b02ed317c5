"""The statement scheduler (codegen/schedule.py): same results to the bit, fewer estimated spills, and
bodies it does not understand left alone."""

from __future__ import annotations

import functools
import subprocess

import casadi as ca
import numpy as np
import pytest

from bench.scaling import chain_urdf
from codegen import emit, schedule
from codegen.emit import make_kernel
from codegen.targets import host
from models.common.rbd import TreeDynamics
from models.common.urdf import parse

HARNESS = """
#include <stdio.h>
#include <math.h>
typedef double m_real;
#define M_LIT(x) ((m_real)(x))
#define M_SIN(x) sin(x)
#define M_COS(x) cos(x)
#define M_SQRT(x) sqrt(x)
#define M_FABS(x) fabs(x)
#define M_FMIN(x, y) fmin(x, y)
#define M_FMAX(x, y) fmax(x, y)
#define M_NOINLINE __attribute__((noinline))
static inline void m_sincos(m_real x, m_real *s, m_real *c) { *s = sin(x); *c = cos(x); }
#define M_SINCOS(x, s, c) m_sincos(x, s, c)
static inline void m_sincos_n(const m_real *x, m_real *s, m_real *c, int n) { while (n--) m_sincos(*x++, s++, c++); }
#define M_SINCOS_N(x, s, c, n) m_sincos_n(x, s, c, n)
%s
int main(void) {
  m_real x[%d], y[%d], z[%d], w[%d];
  const m_real *arg[1] = {x};
  m_real *res[2] = {y, z};
  int i, k;
  for (k = 0; k < 6; ++k) {
    for (i = 0; i < %d; ++i) x[i] = sin(1.7 * i + 0.9 * k) * (1 + k);
    if (m_g_f0(arg, res, 0, w, 0) != 0) return 1;
    for (i = 0; i < %d; ++i) printf("%%a\\n", y[i]);
    for (i = 0; i < %d; ++i) printf("%%a\\n", z[i]);
  }
  return 0;
}
"""


def _graph(seed: int, n_in: int = 6, n_ops: int = 400) -> ca.Function:
    """A random expression graph with shared values, sine-cosine pairs, comparisons and logic (``&&``,
    ``||``: the operators a careless parser takes for an address), min, abs, roots and divisions."""
    rng = np.random.default_rng(seed)
    x = ca.SX.sym("x", n_in)
    vals = [x[i] for i in range(n_in)]
    for _ in range(n_ops):
        a, b = (vals[int(rng.integers(max(0, len(vals) - 40), len(vals)))] for _ in range(2))
        far = vals[int(rng.integers(0, len(vals)))]  # a value read long after it is made
        kind = int(rng.integers(0, 9))
        if kind == 0:
            vals += [ca.sin(a), ca.cos(a) * far]
        elif kind == 1:
            vals.append(ca.logic_and(a > b, far < 0.5) + ca.logic_or(a < 0, b > far))
        elif kind == 2:
            vals.append(ca.if_else(a > far, b, a * 0.5))
        elif kind == 3:
            vals.append(ca.fmin(a, b) + ca.fabs(far))
        elif kind == 4:
            vals.append(ca.sqrt(a * a + 1.0) / (b * b + 2.0))
        else:
            vals.append(a * b + far * 0.25 - 1e-3 * a)
    outs = [vals[int(k)] for k in rng.integers(n_in, len(vals), 40)]
    return ca.Function("g", [x], [ca.vertcat(*outs[:25]), ca.vertcat(*outs[25:])], ["x"], ["y", "z"])


def _run(tmp_path, code: str, name: str, fn: ca.Function, slots: int) -> list[str]:
    src, exe = tmp_path / f"{name}.c", tmp_path / name
    n_in, n_y, n_z = fn.nnz_in(0), fn.nnz_out(0), fn.nnz_out(1)
    src.write_text(HARNESS % (code, n_in, n_y, n_z, max(slots, 1), n_in, n_y, n_z))
    subprocess.run([host.CC, *host.CFLAGS, str(src), "-o", str(exe), "-lm"], check=True)
    return subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_scheduled_kernel_gives_the_same_bits(tmp_path, monkeypatch, seed):
    """Reordered and renamed, whole or cut into parts, a kernel gives CasADi's order's results to the
    bit (the host library is built without contraction) and CasADi's own numbers."""
    fn = _graph(seed)
    given = make_kernel(fn, "m_g_", "m_real", "M", schedule=False).code
    ordered = make_kernel(fn, "m_g_", "m_real", "M").code
    assert ordered != given  # the graph is built so that some order spills less than CasADi's
    monkeypatch.setattr(emit, "split_kernel", functools.partial(emit.split_kernel, above=50, size=40))
    parts = make_kernel(fn, "m_g_", "m_real", "M")
    assert parts.work > 0 and "_SINCOS(" in parts.code and "m_g_part3(" in parts.code
    want = _run(tmp_path, given, "given", fn, 0)
    assert _run(tmp_path, ordered, "ordered", fn, 0) == want
    assert _run(tmp_path, parts.code, "parts", fn, parts.work) == want
    got = np.array([float.fromhex(v) for v in want]).reshape(6, -1)
    for k in range(6):
        xk = np.sin(1.7 * np.arange(fn.nnz_in(0)) + 0.9 * k) * (1 + k)
        ref = np.concatenate([np.array(o).ravel() for o in fn(xk)])
        np.testing.assert_allclose(got[k], ref, rtol=1e-12, atol=1e-12)


def test_the_order_kept_takes_the_fewest_estimated_cycles():
    """The scheduler keeps CasADi's order unless a candidate takes fewer estimated cycles, and on a
    real kernel (a 15-link chain's mass matrix) a candidate does."""
    dyn = TreeDynamics(parse(chain_urdf(15)))
    q = ca.SX.sym("q", dyn.nq)
    fn = ca.Function("g", [q], [dyn.mass_matrix(q)], {"cse": True})
    code = make_kernel(fn, "m_g_", "m_real", "M", schedule=False).code
    body = code[code.index("static int m_g_f0(") :].split("\n")[1:]
    body = body[: body.index("}")]
    parsed = schedule.parse_body(body, "m_real")
    assert parsed is not None
    given = list(range(len(parsed.stmts)))
    best = schedule.best_order(parsed.stmts, parsed.n_values)
    core = schedule.Core()
    cycles = [schedule.estimated_cycles(parsed.stmts, o, parsed.n_values, core) for o in (given, best)]
    assert cycles[1] < 0.85 * cycles[0]
    graph = schedule._Graph.of(parsed.stmts, parsed.n_values)
    for room, by_height in schedule.CANDIDATES:
        order = schedule._order(graph, room, by_height)
        assert cycles[1] <= schedule.estimated_cycles(parsed.stmts, order, parsed.n_values, core)


def test_a_body_it_does_not_understand_is_left_as_it_is():
    body = ["  m_real a0, a1;", "  for (a0=0; a0<3; ++a0) a1=a0;", "  res[0][0]=a1;", "  return 0;"]
    assert schedule.schedule_body(body, "m_real") == body
    body = ["  m_real a0, a1;", "  a1=(a0*2.);", "  res[0][0]=a1;"]  # a0 read before it is made
    assert schedule.schedule_body(body, "m_real") == body


def test_a_work_slot_keeps_the_order_of_its_reads_and_writes():
    """In every candidate order (not only the one kept), a slot is read, written and read again in
    CasADi's order, and what is written is read after."""
    body = [
        "  m_real a0, a1, a2;",
        "  a0=w[1];",
        "  w[1]=(w[1]*M_LIT(2.));",
        "  a1=w[1];",
        "  w[2]=(a0*a0);",
        "  a2=(w[2]+a1);",
        "  res[0][0]=(a2+a0);",
        "  res[0][1]=a1;",  # a store ready early: it would pull its load before the write
    ]
    parsed = schedule.parse_body(body, "m_real")
    assert parsed is not None
    graph = schedule._Graph.of(parsed.stmts, parsed.n_values)
    for room, by_height in schedule.CANDIDATES:
        order = schedule._order(graph, room, by_height)
        assert sorted(order) == list(range(len(parsed.stmts)))
        text = ["".join(parsed.stmts[i].pieces) for i in order]
        kinds = [
            "write" if t.startswith(slot + "=") else "read" for slot in ("w[1]", "w[2]") for t in text if slot in t
        ]
        assert kinds == ["read", "write", "read", "write", "read"], text
