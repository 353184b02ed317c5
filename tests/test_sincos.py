"""The emitter's sine and cosine pairs (``codegen.emit.pair_sincos``): one call where the argument
keeps its value between the two, never where it does not; every biped kernel's pairs found; and the
header's kernel that computes them as accurate as libm's calls."""

from __future__ import annotations

import re
import subprocess

from base import paths
from codegen.emit import hoist_sincos, pair_sincos
from codegen.targets import STRICT

KERNEL = """static int m_f0(const m_real** arg, m_real** res, int* iw, m_real* w, int mem) {
  m_real a0, a1, a2, a3, a4, a5;
  a0=arg[0]? arg[0][0] : 0;
  a1=M_COS(a0);
  a2=(a1*a0);
  a3=M_SIN(a0);
  a4=arg[0]? arg[0][1] : 0;
  a5=M_SIN(a4);
  a4=(a4+a5);
  a1=M_COS(a4);
  a2=M_SIN(a2);
  a2=M_COS(a2);
  if (res[0]!=0) res[0][0]=a3;
  return 0;
}"""


def test_pairs_only_where_the_argument_holds():
    out = pair_sincos(KERNEL, "m_real", "M").splitlines()
    assert "  m_real a6;" in out  # one pair, one new local
    assert "  M_SINCOS(a0, &a6, &a1);" in out and "  a3=a6;" in out  # a0 holds between cos and sin
    assert "  a5=M_SIN(a4);" in out and "  a1=M_COS(a4);" in out  # a4 is assigned between: no pair
    assert "  a2=M_SIN(a2);" in out and "  a2=M_COS(a2);" in out  # the sine overwrites its argument
    assert len(out) == len(KERNEL.splitlines()) + 1


def test_split_parts_and_slots_are_paired_in_their_own_function():
    code = (
        "static M_NOINLINE void m_part0(const m_real** arg, m_real** res, m_real* restrict w) {\n"
        "  w[3]=M_SIN(w[1]);\n  w[4]=M_COS(w[1]);\n}\n"
        "static M_NOINLINE void m_part1(const m_real** arg, m_real** res, m_real* restrict w) {\n"
        "  w[5]=M_COS(w[1]);\n}"
    )
    out = pair_sincos(code, "m_real", "M")
    assert "M_SINCOS(w[1], &w[3], &a0);" in out and "w[4]=a0;" in out
    assert "w[5]=M_COS(w[1]);" in out  # the other part's cosine is its own


def test_every_biped_joint_angle_is_paired():
    """The biped's twelve joints: each kernel that needs both the sine and the cosine of its joint
    angles computes them together, all twelve in one call where the kernel is one function, and no
    lone sine or cosine of them is left."""
    for name in ("mass_matrix", "bias_forces", "inverse_dynamics", "rnea_derivatives", "wbc_qp"):
        text = (paths.generated_dir() / "biped" / f"biped_{name}.c").read_text()
        hoisted = [int(n) for n in re.findall(r"BIPED_SINCOS_N\(hx, hs, hc, (\d+)\);", text)]
        assert hoisted and min(hoisted) >= 2 and sum(hoisted) + len(re.findall(r"BIPED_SINCOS\(", text)) >= 12, name
        if "_part1(" not in text:
            assert hoisted == [12], (name, hoisted)
        assert not re.search(r"BIPED_(SIN|COS)\(", text), name


HOIST = """static int m_f0(const m_real** arg, m_real** res, int* iw, m_real* w, int mem) {
  m_real sc0, sc1, sc2;
  (void)iw; (void)w; (void)mem;
  m_real a0, a1, a2, a3, a4, a5;
  a0=arg[0][3];
  M_SINCOS(a0, &sc0, &a1);
  a2=arg[0][1];
  M_SINCOS(a2, &a3, &sc1);
  a4=(a2*a3);
  M_SINCOS(a4, &a5, &sc2);
  res[0][0]=(sc0+a1+sc1+a5+sc2);
  return 0;
}"""


def test_the_pairs_of_inputs_are_computed_first_and_together():
    out = hoist_sincos(HOIST, "m_real", "M").splitlines()
    at = out.index("  M_SINCOS_N(hx, hs, hc, 2);")
    assert out[at - 2 : at] == ["  hx[0]=arg[0][1];", "  hx[1]=arg[0][3];"]  # in input order
    assert "  sc0=hs[1]; a1=hc[1];" in out and "  a3=hs[0]; sc1=hc[0];" in out
    assert "  M_SINCOS(a4, &a5, &sc2);" in out  # a computed value: left in place
    assert "  a2=arg[0][1];" in out  # still read (a4=a2*a3)
    assert not any("a0" in line for line in out)  # read by its pair only: its load and declaration go
    assert "  m_real a1, a2, a3, a4, a5;" in out
    single = HOIST.replace("  a2=arg[0][1];\n", "  a2=(a1*a1);\n")
    assert hoist_sincos(single, "m_real", "M") == single  # one pair of an input: nothing to gain


PROBE = r"""
#include <float.h>
#include <math.h>
#include <stdio.h>
#include "biped_real.h"
/* The header's sine and cosine against libm's (double) on angles spread over the reduced range, at
 * and next to multiples of pi/2, beyond the range and non-finite: the worst error in units of the
 * last place of the precision's epsilon, and whether the non-finite ones give NaN. */
int main(void) {
  double worst = 0.0;
  int nan_ok = 1;
  const double unit = (double)(sizeof(biped_real) == sizeof(float) ? FLT_EPSILON : DBL_EPSILON);
  const double span = sizeof(biped_real) == sizeof(float) ? 600.0 : 9000.0;
  for (long i = 0; i <= 400000; ++i) {
    double x = -span + 2.0 * span * (double)i / 400000.0;
    if (i % 4 == 1) x = (double)(i - 200000) * 1.5707963267948966;    /* k pi/2 */
    if (i % 4 == 2) x = (double)(i % 1000) * 1e-3 - 0.5;               /* small */
    const biped_real xr = (biped_real)x;
    biped_real s, c;
    biped_sincos(xr, &s, &c);
    const double es = fabs((double)s - sin((double)xr)), ec = fabs((double)c - cos((double)xr));
    if (es / unit > worst) worst = es / unit;
    if (ec / unit > worst) worst = ec / unit;
  }
  const biped_real odd[3] = {(biped_real)NAN, (biped_real)INFINITY, -(biped_real)INFINITY};
  for (int k = 0; k < 3; ++k) {
    biped_real s, c;
    biped_sincos(odd[k], &s, &c);
    nan_ok &= (s != s) && (c != c);
  }
  printf("%.3f %d\n", worst, nan_ok);
  return 0;
}
"""


def test_the_header_sine_and_cosine_are_within_an_ulp_or_two_of_libm(tmp_path):
    """``<model>_sincos`` (real.h) in double and in single, built with the strict flags: its worst
    error against libm on 400,001 angles (over the reduced range, at multiples of pi/2, small ones and
    beyond the range where it calls libm) is at most two units of the precision's epsilon, and a NaN
    or an infinity gives NaN."""
    src = tmp_path / "probe.c"
    src.write_text(PROBE)
    for flags, bound in (([], 2.0), (["-DROUGHGEN_SINGLE"], 2.0)):
        exe = tmp_path / ("probe" + "".join(flags))
        subprocess.run(
            ["gcc", *STRICT, "-O2", *flags, f"-I{paths.generated_dir() / 'biped'}", str(src), "-o", str(exe), "-lm"],
            check=True,
        )
        worst, nan_ok = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
        assert float(worst) <= bound and nan_ok == "1", (flags, worst, nan_ok)
