"""The emitter's sine and cosine pairs (``codegen.emit.pair_sincos``): one call where the argument
keeps its value between the two, never where it does not; and every biped kernel's pairs found."""

from __future__ import annotations

import re

from base import paths
from codegen.emit import pair_sincos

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
    assert "  m_real sc0;" in out  # one pair, one local
    assert "  M_SINCOS(a0, &sc0, &a1);" in out and "  a3=sc0;" in out  # a0 holds between cos and sin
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
    assert "M_SINCOS(w[1], &w[3], &sc0);" in out and "w[4]=sc0;" in out
    assert "w[5]=M_COS(w[1]);" in out  # the other part's cosine is its own


def test_every_biped_joint_angle_is_paired():
    """The biped's twelve joints: each kernel that needs both the sine and the cosine of its joint
    angles makes one call per joint, and no lone sine or cosine of them is left."""
    for name in ("mass_matrix", "bias_forces", "inverse_dynamics", "rnea_derivatives", "wbc_qp"):
        text = (paths.generated_dir() / "biped" / f"biped_{name}.c").read_text()
        assert len(re.findall(r"BIPED_SINCOS\(", text)) == 12, name
        assert not re.search(r"BIPED_(SIN|COS)\(", text), name
