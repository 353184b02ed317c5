"""The bench's Pinocchio harness (bench/pinocchio_harness.cpp): its crba + rnea, mapped to our joint
order, equal the generated C called through the loader; its quick timing mode runs; a missing SDK or
an unsuitable model gives a reason, not a crash. No timing is asserted."""

from __future__ import annotations

import numpy as np
import pytest

from bench import pinocchio as pb
from codegen.generate import read_manifest
from tests.conftest import assert_close, library

MODEL = "biped"
RTOL = 1e-9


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
    assert res["max_rel_diff_M"] <= RTOL and res["max_rel_diff_b"] <= RTOL, res
    fns = library(MODEL).functions
    nv = 6 + len(built.joints)
    for k, ((q, v), pin) in enumerate(zip(sets, res["pinocchio"], strict=True)):
        m_pin, b_pin = np.array(pin["M"]).reshape(nv, nv), np.array(pin["b"])
        m_gen, b_gen = fns["mass_matrix"](q=q)["M"], fns["bias_forces"](q=q, v=v)["b"]
        scale_m, scale_b = np.abs(m_pin).max(), np.abs(b_pin).max()
        assert_close(m_gen, m_pin, rtol=RTOL, atol=RTOL * scale_m, what=f"M, state {k}")
        assert_close(b_gen, b_pin, rtol=RTOL, atol=RTOL * scale_b, what=f"b, state {k}")


def test_quick_timing_mode(built: pb.Built) -> None:
    res = pb.call(built, pb.states(len(built.joints), n=3), "time", "5", "0")
    assert res["status"] == 0
    for side in ("generated", "pinocchio"):
        assert res[side]["batch"] >= 1 and len(res[side]["ns"]) == 5 and min(res[side]["ns"]) > 0
    row = pb.run(built, samples=5, target_ns=1000)
    assert "skipped" not in row, row
    assert row["ratio"] > 0 and row["max_rel_diff"] <= RTOL
    assert any(line.startswith(f"| {MODEL} | ") for line in pb.markdown({"pinocchio": {MODEL: row}}))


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
    assert isinstance(again, pb.Built) and again.exe == built.exe
