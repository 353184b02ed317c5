"""The emitter on tiny CasADi functions, kept as text: a change in what it writes is a reviewable diff
of ``tests/golden/emit/<case>.c`` (accept it with ``make test-update``)."""

from __future__ import annotations

import os
import re
import subprocess

import casadi as ca
import numpy as np
import pytest

from codegen.emit import EmitError, _check_calls, drop_null_guards, make_kernel, precision_neutral, split_kernel
from codegen.targets import host
from tests.conftest import ROOT

GOLDEN = ROOT / "tests" / "golden" / "emit"


def _cases() -> dict[str, ca.Function]:
    x, a = ca.SX.sym("x", 2), ca.SX.sym("A", 2, 3)
    return {
        "literal": ca.Function("lit", [x], [2.5 * x + 1e-3 * ca.sin(x[0])], ["x"], ["y"]),
        "transpose": ca.Function("tr", [a], [a.T], ["A"], ["At"]),
        "math": ca.Function("mth", [x], [ca.vertcat(ca.atan2(x[0], x[1]), ca.sqrt(ca.fabs(x[0])) ** 3)], ["x"], ["y"]),
    }


CASES = _cases()


@pytest.mark.parametrize("case", sorted(CASES))
def test_kernel_golden(case):
    code = make_kernel(CASES[case], f"m_{case}_", "m_real", "M").code
    path = GOLDEN / f"{case}.c"
    if os.environ.get("ROUGHGEN_UPDATE_GOLDEN") == "1":
        path.write_text(code)
    assert code == path.read_text(), f"the emitter's output for '{case}' changed: review it, then make test-update"


def test_a_literal_in_a_comment_is_left_alone():
    code = "/* scale 2.5, sin(x) */ a0 = 2.5; a1 = sin(a0); /* 1e-3 */ a2 = .5e1;"
    assert precision_neutral(code, "M") == (
        "/* scale 2.5, sin(x) */ a0 = M_LIT(2.5); a1 = M_SIN(a0); /* 1e-3 */ a2 = M_LIT(.5e1);"
    )


@pytest.mark.parametrize(
    ("code", "words"),
    [
        ("a0 = frexp(a1);", "it uses 'frexp', which has no C99 function"),
        ("double a0;", "concrete floating type"),
        ("a0 = M_SIN(a1);", None),
    ],
)
def test_an_unknown_call_or_type_is_an_error(code, words):
    if words is None:
        _check_calls(code, "f", "m_f_", "M")
        return
    with pytest.raises(EmitError, match=words):
        _check_calls(code, "f", "m_f_", "M")


HARNESS = """
#include <stdio.h>
#include <math.h>
#ifdef ROUGHGEN_SINGLE
typedef float m_real;
#define M_LIT(x) ((m_real)(x##f))
#define M_SIN(x) sinf(x)
#else
typedef double m_real;
#define M_LIT(x) ((m_real)(x))
#define M_SIN(x) sin(x)
#endif
%s
int main(void) {
  const m_real x[2] = {M_LIT(0.7), M_LIT(-1.3)};
  m_real y[2];
  const m_real *arg[1] = {x};
  m_real *res[1] = {y};
  if (m_literal_f0(arg, res, 0, 0, 0) != 0) return 1;
  printf("%%.17e %%.17e\\n", (double)y[0], (double)y[1]);
  return 0;
}
"""


@pytest.mark.parametrize("precision", ["double", "single"])
def test_the_kernel_computes_in_either_precision(tmp_path, precision):
    """The literal kernel compiled strictly in double and single precision gives CasADi's numbers."""
    src = tmp_path / "k.c"
    src.write_text(HARNESS % (GOLDEN / "literal.c").read_text())
    exe = tmp_path / "k"
    flags = ["-DROUGHGEN_SINGLE"] if precision == "single" else []
    subprocess.run([host.CC, *host.CFLAGS, *flags, str(src), "-o", str(exe), "-lm"], check=True)
    got = np.array([float(v) for v in subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()])
    want = np.array(CASES["literal"](np.array([0.7, -1.3]))).ravel()
    tol = 1e-15 if precision == "double" else 1e-6
    assert np.max(np.abs(got - want) / np.abs(want)) < tol


SPLIT_HARNESS = """
#include <stdio.h>
#include <math.h>
typedef double m_real;
#define M_LIT(x) ((m_real)(x))
#define M_SIN(x) sin(x)
#define M_COS(x) cos(x)
#define M_NOINLINE __attribute__((noinline))
%s
int main(void) {
  const m_real x[3] = {0.7, -1.3, 0.4};
  m_real y[%d], w[%d];
  const m_real *arg[1] = {x};
  m_real *res[1] = {y};
  int i;
  if (m_long_f0(arg, res, 0, w, 0) != 0) return 1;
  for (i = 0; i < %d; ++i) printf("%%.17e\\n", y[i]);
  return 0;
}
"""


def test_a_long_kernel_in_parts_computes_the_same_operations(tmp_path):
    """Split into parts, a kernel whose values are read many parts after they are made gives the
    whole kernel's numbers bit for bit (same statements, same order) and CasADi's."""
    x = ca.SX.sym("x", 3)
    vals = [x[0], x[1], x[2]]
    for k in range(80):
        vals.append(ca.sin(vals[-1]) * vals[k // 3] + ca.cos(vals[-3]))
    out = ca.vertcat(*vals[-5:], vals[12], vals[40])
    fn = ca.Function("long", [x], [out], ["x"], ["y"])
    whole = make_kernel(fn, "m_long_", "m_real", "M", pair=False).code  # split as CasADi wrote it
    assert "part0" not in whole  # far below the size at which the generator splits
    split, slots = split_kernel(whole, "m_long_", "m_real", "M", above=20, size=15)
    n_parts = split.count("static M_NOINLINE void m_long_part")
    n_stmts = len(re.findall(r"^  (?:a\d+=|res\[)", whole, flags=re.M))
    assert n_stmts // 22 <= n_parts <= n_stmts // 7  # 15 statements a part, give or take half a part
    crossing = len(re.findall(r"^  w\[\d+\]=", split, flags=re.M))  # each value that crosses parts
    assert 0 < slots < crossing  # a slot is reused once its value's last reader is done

    def run(code: str, name: str) -> np.ndarray:
        src, exe = tmp_path / f"{name}.c", tmp_path / name
        src.write_text(SPLIT_HARNESS % (code, out.numel(), max(slots, 1), out.numel()))
        subprocess.run([host.CC, *host.CFLAGS, str(src), "-o", str(exe), "-lm"], check=True)
        return np.array([float(v) for v in subprocess.run([str(exe)], capture_output=True, text=True).stdout.split()])

    got_whole, got_split = run(whole, "whole"), run(split, "split")
    np.testing.assert_array_equal(got_split, got_whole)
    want = np.array(fn(np.array([0.7, -1.3, 0.4]))).ravel()
    np.testing.assert_allclose(got_split, want, rtol=1e-14, atol=0)


def test_every_argument_is_read_and_every_result_stored_without_a_null_test():
    """The entry points set every ``arg`` and ``res`` (``function.c.jinja``): CasADi's tests for a left-out
    port go, and nothing else of its statements changes."""
    code = make_kernel(CASES["literal"], "m_literal_", "m_real", "M").code
    assert "!=0" not in code and "? arg" not in code
    assert re.search(r"^  res\[0\]\[1\]=a\d+;$", code, re.M) and re.search(r"^  a\d+=arg\[0\]\[1\];$", code, re.M)
    assert drop_null_guards("  if (res[1]!=0) res[1][4]=a3;\n  a5=arg[2]? arg[2][0] : 0;") == (
        "  res[1][4]=a3;\n  a5=arg[2][0];"
    )


def test_a_kernel_at_or_below_the_limit_stays_whole():
    code = make_kernel(CASES["literal"], "m_literal_", "m_real", "M").code
    assert split_kernel(code, "m_literal_", "m_real", "M", above=100, size=1) == (code, 0)
