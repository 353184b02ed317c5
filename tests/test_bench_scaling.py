"""The scaling bench's cheap parts: the URDF copies it times and the table it writes."""

from __future__ import annotations

import numpy as np

from bench.scaling import chain_urdf, markdown, prepare
from models.common.urdf import parse

BROKEN = """<robot name="r">
  <link name="base"><inertial><mass value="2"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.001" iyy="0.001" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <joint name="ja" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
  <joint name="jb" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/><mimic joint="ja"/></joint>
</robot>
"""


def test_prepare_fixes_mimic_joints_and_mends_only_the_inertia_the_parser_refuses(tmp_path):
    src = tmp_path / "src.urdf"
    src.write_text(BROKEN)
    changes = prepare(src, tmp_path / "out.urdf")
    assert changes == [
        "joint jb: mimic -> fixed",
        "link a: inertia moments [0.001, 0.001, 0.01] -> [0.005, 0.005, 0.01]",
    ]
    tree = parse(tmp_path / "out.urdf")  # the parser's checks now pass
    assert [j.name for j in tree.moving] == ["ja"]
    np.testing.assert_allclose(np.diag(tree.inertials["b"].inertia), [0.01, 0.01, 0.01])  # left as it was


def test_prepare_keeps_mimic_joints_when_asked(tmp_path):
    src = tmp_path / "src.urdf"
    src.write_text(BROKEN)
    assert "joint jb: mimic -> fixed" not in prepare(src, tmp_path / "out.urdf", keep_mimic=True)
    tree = parse(tmp_path / "out.urdf")
    assert [j.name for j in tree.moving] == ["ja", "jb"] and [j.name for j in tree.independent] == ["ja"]


def test_the_synthetic_chain_parses_with_its_links():
    tree = parse(chain_urdf(5))
    assert len(tree.moving) == 5 and [j.axis.tolist() for j in tree.moving[:3]] == [[0, 0, 1], [0, 1, 0], [1, 0, 0]]


def test_the_table_gives_each_ratio_its_range_and_says_what_was_skipped():
    q = {"ratio": 0.3, "ratio_builds": [0.28, 0.3, 0.35], "generated_ns": 1200.0, "pinocchio_ns": 4000.0}
    row = {
        "nv": 18,
        "generate_s": 1.0,
        "compile_s": 6.0,
        "gcc_peak_mb": 130.0,
        "compile": {"mass_matrix": {"ops": 1439, "c_bytes": 1000}, "bias_forces": {"ops": 10, "c_bytes": 500}},
        "quantities": {"mass_matrix+bias_forces": q, "forward_dynamics": q},
        "pipeline": {"total_s": 4.0, "generate_peak_mb": 90.0, "build_peak_mb": 95.0},
    }
    bench = {"scaling": {"robots": {"biped": row, "g1": {"nv": 35, "skipped": "not installed"}}}}
    text = "\n".join(markdown(bench))
    assert (
        "| biped (floating) | 18 | 1,439 | - / 0.30 (0.28-0.35), 1.20 vs - vs 4.00 us | - / 0.30 (0.28-0.35), 1.20 vs "
        "- vs 4.00 us |" in text
    )
    assert "| not generated | 1,500 |" in text and "| 4.0 | 95 |" in text
    assert "| g1 | 35 | skipped: not installed |" in text
    panda = {**row, "nv": 8, "base": "fixed", "mimic": 1, "refused_by_pinocchio": ["forward_dynamics"]}
    text = "\n".join(markdown({"scaling": {"robots": {"panda": panda}}}))
    assert (
        "| panda (fixed, 1 mimic) | 8 | 1,439 | - / 0.30 (0.28-0.35), 1.20 vs - vs 4.00 us | Pinocchio 4.1 has none for"
        in text
    )
    made = {**q, "ratio_codegen": 0.6, "ratio_codegen_builds": [0.55, 0.6, 0.7], "codegen_ns": 2000.0}
    both = {**row, "quantities": {"mass_matrix+bias_forces": made}}
    text = "\n".join(markdown({"scaling": {"robots": {"biped": both}}}))
    assert "| 0.60 (0.55-0.70) / 0.30 (0.28-0.35), 1.20 vs 2.00 vs 4.00 us |" in text
