"""The static figures of built code (``codegen/objstats.py``): floating-point instructions and maths
library calls per function, on code of known content for the host and the Cortex-M4, and through
``roughgen list`` and the bench's rows."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from codegen.objstats import ARM_FP, X86_FP, Figures, figures, library_figures, owned, parse
from codegen.targets import cortex_m4, host
from codegen.targets.host.build import build_host

#: Each function's floating-point operations are known: ``mix`` 3 (a product, a quotient, a sum),
#: ``trig`` one sum and a sine and a cosine, ``top`` calls both and adds once; ``mix_part0`` is a part
#: of ``mix`` by name (as the generator splits a large function), ``other`` is not reached.
SOURCE = """
#include <math.h>
__attribute__((noinline)) double mix_part0(double a, double b) { return a * b + a / b; }
__attribute__((noinline)) double mix(double a, double b) { return mix_part0(a, b); }
__attribute__((noinline)) double trig(double a) { return sin(a) + cos(a * 0.5); }
double top(double a, double b) { return mix(a, b) + trig(a); }
double other(double a) { return a - 1.0; }
"""


def test_parts_are_owned_by_name_only():
    assert owned("biped_mass_matrix", "biped_mass_matrix")
    assert owned("biped_mass_matrix", "biped_mass_matrix_part12") and owned("sixtrack_ctrl", "sixtrack_ctrl_f0")
    assert not owned("biped_wbc_qp", "biped_wbc_qp_part_cycles")  # a hand-written function, not a part
    assert not owned("sixtrack_ctrl", "sixtrack_ctrl_step") and not owned("biped_com", "biped_com_x")


def test_reachable_code_counted_once():
    """A helper two functions call is counted once in a function that reaches it twice."""
    text = "\n".join(
        [
            "0000000000001000 <f>:",
            "    1000:\tmulsd  %xmm1,%xmm0",
            "    1004:\tcall   2000 <h>",
            "    1008:\tcall   3000 <g>",
            "    100c:\tjmp    1000 <f+0x0>",
            "0000000000002000 <h.constprop.0>:",
            "    2000:\tvfmadd231sd %xmm2,%xmm1,%xmm0",
            "    2005:\tcall   1100 <sin@plt>",
            "0000000000003000 <g>:",
            "    3000:\tcall   2000 <h.constprop.0>",
            "    3004:\taddpd  %xmm1,%xmm0",
            "    3008:\txorpd  %xmm1,%xmm1",
            "    300c:\tcall   1110 <sqrt@plt>",
        ]
    )
    got = figures(*parse(text, X86_FP), ["f", "g"])
    assert got["f"] == Figures(3, {"sin": 1, "sqrt": 1})  # mulsd, vfmadd231sd, addpd; xorpd is not arithmetic
    assert got["g"] == Figures(2, {"sin": 1, "sqrt": 1})


def test_arm_mnemonics():
    for op in ("vadd.f32", "vfma.f32", "vdiv.f32", "vsqrt.f32", "vnmul.f32", "vmul.f64"):
        assert ARM_FP.match(op), op
    for op in ("vldr", "vmov.f32", "vcmp.f32", "vcvt.f32.s32", "add", "vpush"):
        assert not ARM_FP.match(op), op


def test_host_object_of_known_content(tmp_path):
    src = tmp_path / "known.c"
    src.write_text(SOURCE)
    lib = tmp_path / "libknown.so"
    subprocess.run([host.CC, "-O2", "-fPIC", "-shared", str(src), "-o", str(lib), "-lm"], check=True)
    got = library_figures([lib], ["mix", "trig", "top", "other"])
    assert got["mix"].fp == 3 and got["mix"].libm == {}
    assert got["trig"].fp == 2 and sum(got["trig"].libm.values()) == 2, got["trig"]  # a*0.5 and the sum
    assert got["top"].fp == got["mix"].fp + got["trig"].fp + 1
    assert got["other"].fp == 1


@pytest.mark.skipif(shutil.which(cortex_m4.CC) is None, reason="arm-none-eabi-gcc not installed")
def test_cortex_m4_object_of_known_content(tmp_path):
    """Single precision with the target's flags: a product feeding a sum is one fused multiply-add."""
    src = tmp_path / "known.c"
    src.write_text(SOURCE.replace("double", "float").replace("sin(", "sinf(").replace("cos(", "cosf("))
    obj = tmp_path / "known.o"
    subprocess.run([cortex_m4.CC, *cortex_m4.CFLAGS, "-c", str(src), "-o", str(obj)], check=True)
    got = library_figures([obj], ["mix", "trig", "top", "other"], arm=True)
    assert got["mix"].fp == 2, got  # vdiv, vfma
    assert got["trig"].libm == {"sin": 1, "cos": 1}, got
    assert got["other"].fp == 1


def test_list_gives_the_host_figures():
    build_host("rover", "double")
    r = subprocess.run([sys.executable, "-m", "roughgen.cli", "list", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    fns = json.loads(r.stdout)["rover"]["functions"]
    assert all("host" in f["fp"] for f in fns.values()), {k: f["fp"] for k, f in fns.items()}
    ctrl = fns["ctrl"]["fp"]["host"]
    assert ctrl["fp"] > 100 and ctrl["libm"].get("atan2", 0) > 0, ctrl
    text = subprocess.run([sys.executable, "-m", "roughgen.cli", "list"], capture_output=True, text=True).stdout
    assert f"ops={fns['ctrl']['ops']}  host fp={ctrl['fp']}" in text, text[:2000]


def test_an_objects_call_is_named_by_its_relocation():
    """In an object not yet linked a call's target is its relocation's symbol (with an addend)."""
    text = "\n".join(
        [
            "0000000000000000 <f>:",
            "   0:\tmulsd  %xmm1,%xmm0",
            "   4:\tcall   9 <f+0x9>",
            "\t\t\t5: R_X86_64_PLT32\tsincos-0x4",
            "   9:\tcall   e <f+0xe>",
            "\t\t\ta: R_X86_64_PLT32\tg-0x4",
            "0000000000000010 <g>:",
            "  10:\tdivsd  %xmm1,%xmm0",
        ]
    )
    assert figures(*parse(text, X86_FP), ["f"])["f"] == Figures(2, {"sincos": 1})
