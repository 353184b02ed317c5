"""The bench's Pinocchio harness (bench/pinocchio_harness.cpp): each quantity's Pinocchio outputs,
mapped to our joint order, equal the generated C called through the loader; its timing mode runs in
every build; a missing SDK, an unsuitable model or a failing compile gives a reason, not a crash.
No timing is asserted."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from bench import native, scaling
from bench import pinocchio as pb
from codegen.generate import read_manifest, render_def
from models.common.urdf_model import FRAMES_FILE, leaf_links
from models.common.urdf_model import build as urdf_build
from tests.conftest import assert_close, library

MODEL = "biped"
RTOL = 1e-9
#: Each quantity's generated calls, and which of their outputs the harness concatenates.
OUTPUTS = {
    "mass_matrix": ["M"],
    "bias_forces": ["b"],
    "inverse_dynamics": ["tau"],
    "forward_dynamics": ["a"],
    "rnea_derivatives": ["dtau_dq", "dtau_dv"],
}
INPUTS = {
    "mass_matrix": ("q",),
    "bias_forces": ("q", "v"),
    "inverse_dynamics": ("q", "v", "a"),
    "forward_dynamics": ("q", "v", "tau"),
    "rnea_derivatives": ("q", "v", "a"),
}


@pytest.fixture(scope="module")
def built() -> pb.Built:
    sdk = pb.find_sdk()
    if isinstance(sdk, pb.Skip):
        pytest.skip(f"Pinocchio C++ SDK missing: {sdk.reason}")
    found = pb.applicable(MODEL, read_manifest(MODEL))
    if isinstance(found, pb.Skip):
        pytest.skip(found.reason)
    b = pb.build(MODEL, read_manifest(MODEL))
    if isinstance(b, pb.Skip):  # the SDK is there: a build failure is a bug
        pytest.fail(b.reason)
    return b


def test_pinocchio_equals_generated_c(built: pb.Built) -> None:
    sets = pb.states(len(built.joints), n=4, seed=7)
    res = pb.call(built, sets, "check")
    assert res["status"] == 0 and res["states"] == len(sets)
    assert set(res["quantities"]) == {"mass_matrix+bias_forces", *OUTPUTS}, res["quantities"].keys()
    fns = library(MODEL).functions
    for name, quantity in res["quantities"].items():
        assert quantity["max_rel_diff"] <= RTOL, (name, quantity["max_rel_diff"])
        for k, (state, pin) in enumerate(zip(sets, quantity["pinocchio"], strict=True)):
            x = dict(zip(("q", "v", "a", "tau"), state, strict=True))
            ours = []
            for fn in quantity["generated_calls"]:
                out = fns[fn](**{i: x[i] for i in INPUTS[fn]})
                ours += [np.ravel(out[o]) for o in OUTPUTS[fn]]
            ref = np.array(pin)
            assert_close(np.concatenate(ours), ref, rtol=RTOL, atol=RTOL * np.abs(ref).max(), what=f"{name}, state {k}")


def test_pinocchio_generated_code_equals_ours(built: pb.Built) -> None:
    """Pinocchio's generated code (CppADCodeGen), every variant of every quantity, equals our generated C
    on every state (its outputs mapped to our order in the harness), and is timed beside both."""
    lacking = pb.pcg.missing(built.sdk)
    if lacking is not None:  # CppAD or CppADCodeGen not installed: the one reason to skip
        pytest.skip(lacking.reason)
    assert isinstance(built.codegen, pb.pcg.Built), built.codegen  # installed: a failed build is a bug
    made = {v.quantity for v in built.codegen.variants}
    assert made == set(OUTPUTS), made
    assert {v.label for v in built.codegen.variants} >= {"crba(LOCAL)", "CodeGenCRBA (crba WORLD)", "aba(LOCAL)"}
    res = pb.call(built, pb.states(len(built.joints), n=4, seed=11), "check")
    for name, q in res["quantities"].items():
        assert q["max_rel_diff_codegen"] <= RTOL, (name, q["max_rel_diff_codegen"])
    res = pb.call(built, pb.states(len(built.joints), n=3), "time", "3", "0")
    for name, q in res["quantities"].items():
        assert q["codegen"] and all(len(v["ns"]) == 3 and min(v["ns"]) > 0 for v in q["codegen"].values()), name
    both = res["quantities"]["mass_matrix+bias_forces"]["codegen"]
    assert "crba(LOCAL)+nonLinearEffects" in both and len(both) == 2, both.keys()


def test_a_sdk_without_code_generation_keeps_the_other_columns(built: pb.Built, monkeypatch, tmp_path) -> None:
    """Without CppADCodeGen the harness still builds (here, in a folder of its own, with the compiled
    harness object) and times ours against plain Pinocchio; the codegen column says why it is empty."""
    monkeypatch.setattr(pb.pcg, "NEED", (*pb.pcg.NEED, "include/no/such/header.hpp"))
    found = pb.applicable(MODEL, read_manifest(MODEL))
    assert not isinstance(found, pb.Skip)
    urdf, _ = found
    row = pb.build_from(MODEL, pb.paths.generated_dir() / MODEL, read_manifest(MODEL), urdf, tmp_path)
    assert isinstance(row, pb.Built) and isinstance(row.codegen, pb.Skip), row
    assert "cmeel-cppadcodegen" in row.codegen.reason and "no/such/header" in row.codegen.reason
    timed = pb.run(row, samples=3, target_ns=0)
    assert "skipped" not in timed and "codegen_skipped" in timed
    assert all("codegen_ns" not in q for q in timed["quantities"].values())
    assert any("no Pinocchio codegen column" in line for line in pb.markdown({"pinocchio": {MODEL: timed}}))


def test_timing_mode_runs_in_every_build(built: pb.Built) -> None:
    assert len(built.exes) == pb.N_BUILDS
    res = pb.call(built, pb.states(len(built.joints), n=3), "time", "5", "0")
    assert res["status"] == 0
    for name, q in res["quantities"].items():
        assert q["generated"]["batch"] >= 1 and len(q["generated"]["ns"]) == 5 and min(q["generated"]["ns"]) > 0, name
        assert q["pinocchio"] and all(len(v["ns"]) == 5 for v in q["pinocchio"].values()), name
    row = pb.run(built, samples=5, target_ns=1000)
    assert "skipped" not in row, row
    assert row["builds"] == pb.N_BUILDS and row["ratio"] > 0 and row["max_rel_diff"] <= RTOL
    mb = row["quantities"][pb.HEADLINE]
    assert mb["fastest"] in mb["pinocchio"] and len(mb["ratio_builds"]) == pb.N_BUILDS
    if isinstance(built.codegen, pb.Built):
        assert mb["codegen_fastest"] in mb["codegen"] and len(mb["ratio_codegen_builds"]) == pb.N_BUILDS
    assert set(row["compile"]) == set(OUTPUTS) and all(c["c_bytes"] > 0 for c in row["compile"].values())
    lines = pb.markdown({"pinocchio": {MODEL: row}})
    assert sum(line.startswith(f"| {MODEL} | ") for line in lines) == len(row["quantities"])


def test_the_builds_differ_in_link_order(built: pb.Built) -> None:
    orders = [next(c for c in built.commands if c[-1] == str(exe)) for exe in built.exes]
    assert len({tuple(o) for o in orders}) == pb.N_BUILDS


def test_no_sdk_or_no_urdf_gives_a_reason(tmp_path, monkeypatch) -> None:
    skip = pb.build("sixtrack", read_manifest("sixtrack"))
    assert isinstance(skip, pb.Skip) and "model.urdf" in skip.reason
    monkeypatch.setenv("ROUGHGEN_PINOCCHIO_PREFIX", str(tmp_path))
    sdk = pb.find_sdk()
    assert isinstance(sdk, pb.Skip) and "lacks" in sdk.reason and "crba.hpp" in sdk.reason
    if not isinstance(pb.applicable(MODEL, read_manifest(MODEL)), pb.Skip):
        row = pb.build(MODEL, read_manifest(MODEL))
        assert isinstance(row, pb.Skip) and "lacks" in row.reason
        assert pb.summary({"skipped": row.reason}).startswith("skipped: ")


def test_a_failing_compile_gives_a_reason(tmp_path, monkeypatch) -> None:
    if isinstance(pb.find_sdk(), pb.Skip) or isinstance(pb.applicable(MODEL, read_manifest(MODEL)), pb.Skip):
        pytest.skip("needs the Pinocchio C++ SDK and the generated biped")
    monkeypatch.setattr(pb.paths, "build_dir", lambda: tmp_path)
    monkeypatch.setattr(pb, "CFLAGS", [*pb.CFLAGS, "-fno-such-option"])
    row = pb.build(MODEL, read_manifest(MODEL))
    assert isinstance(row, pb.Skip) and "did not build" in row.reason and "no-such-option" in row.reason, row


def test_without_compiling_a_missing_harness_is_skipped_with_the_way_to_build_it(tmp_path, monkeypatch) -> None:
    if isinstance(pb.find_sdk(), pb.Skip) or isinstance(pb.applicable(MODEL, read_manifest(MODEL)), pb.Skip):
        pytest.skip("needs the Pinocchio C++ SDK and the generated biped")
    monkeypatch.setattr(pb.paths, "build_dir", lambda: tmp_path)  # nothing built here
    row = pb.build(MODEL, read_manifest(MODEL), may_compile=False)
    assert isinstance(row, pb.Skip) and "roughgen bench" in row.reason, row
    assert not list(tmp_path.rglob("*.o"))


def test_without_compiling_a_built_harness_is_used(built: pb.Built) -> None:
    again = pb.build(MODEL, read_manifest(MODEL), may_compile=False)
    assert isinstance(again, pb.Built) and again.exes == built.exes


def test_measured_counts_the_compiler_not_the_spawner(tmp_path) -> None:
    """gcc's cc1 (tens of MB) is in the peak; this Python process's memory (copied by a fork) is not."""
    (tmp_path / "a.c").write_text("int f(int x) { return 2 * x; }\n")
    proc, seconds, peak = native.measured(["gcc", "-c", "-o", str(tmp_path / "a.o"), str(tmp_path / "a.c")])
    assert proc.returncode == 0 and seconds > 0 and peak > 5, peak
    idle, _, idle_peak = native.measured(["true"])
    assert idle.returncode == 0 and idle_peak < 5, idle_peak
    failed, _, _ = native.measured(["false"])
    assert failed.returncode == 1


def test_a_fixed_base_arm_with_a_mimic_finger_equals_pinocchio(built: pb.Built, tmp_path) -> None:
    """Panda (fixed base, the second finger mimicking the first) through the same harness: mass matrix,
    bias forces and RNEA against Pinocchio's model with the mimic joint made, ABA and the RNEA
    derivatives listed as refused (Pinocchio 4.1 has none for mimic joints)."""
    panda = next(r for r in scaling.ROBOTS if r.name == "panda")
    source = panda.path()
    if source is None:
        pytest.skip("example-robot-data is not installed")
    urdf = tmp_path / "model.urdf"
    scaling.prepare(source, urdf, keep_mimic=True)
    (tmp_path / FRAMES_FILE).write_text('base = "fixed"\n')
    tree = pb.robot_tree(urdf)
    mdef = urdf_build("panda", tree, leaf_links(tree), scaling.DYNAMICS)
    files, manifest = render_def(mdef, "test:panda", lambda _msg: None)
    gen = tmp_path / "generated"
    gen.mkdir()
    for name, text in files.items():
        (gen / name).write_text(text)
    arm = pb.build_from("panda", gen, manifest, urdf, tmp_path / "bench")
    assert not isinstance(arm, pb.Skip), arm
    assert not arm.floating and arm.mimics == (("panda_finger_joint2", "panda_finger_joint1", 1.0, 0.0),)
    res = pb.call(arm, pb.states(len(arm.joints), n=4, floating=False), "check")
    assert res["status"] == 0 and res["nv"] == 8
    assert res["refused"] == ["forward_dynamics", "rnea_derivatives"]
    assert set(res["quantities"]) == {"mass_matrix+bias_forces", "mass_matrix", "bias_forces", "inverse_dynamics"}
    assert all(q["max_rel_diff"] <= RTOL for q in res["quantities"].values()), res["quantities"]


def test_a_slow_step_is_announced_before_it_runs_and_not_when_it_is_fresh(tmp_path, monkeypatch, capsys) -> None:
    """The harness's compile takes minutes: ``step`` says so before running it, and nothing once built."""
    src, out = tmp_path / "a.cpp", tmp_path / "a.o"
    src.write_text("int a;\n")

    def run(cmd, cwd=None, env=None):
        out.write_bytes(b"object")
        return subprocess.CompletedProcess(cmd, 0, "", ""), 1.0, 10.0

    monkeypatch.setattr(native, "measured", run)
    native.step(["g++", "-c", str(src)], [src], out, True, "bench: compiling the Pinocchio harness")
    assert capsys.readouterr().err == "bench: compiling the Pinocchio harness\n"
    native.step(["g++", "-c", str(src)], [src], out, True, "bench: compiling the Pinocchio harness")
    assert capsys.readouterr().err == ""  # fresh: not run, not announced
