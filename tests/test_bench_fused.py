"""The fused-terms harness (``bench/fused.py``): it calls what it says on the same states, and refuses
a harness whose fused outputs do not equal the separate ones."""

from __future__ import annotations

import json

import pytest

from bench import fused
from bench.pinocchio import N_BUILDS
from codegen.generate import read_manifest
from codegen.registry import load_model


@pytest.fixture(scope="module")
def biped() -> tuple[dict, object]:
    return read_manifest("biped"), load_model("biped").samplers[fused.FUSED]


def test_every_build_times_the_six_entries_and_checks_their_outputs(biped) -> None:
    manifest, sampler = biped
    assert fused.applicable(manifest)
    row = fused.run("biped", manifest, sampler, "quick")
    assert len(row["builds"]) == N_BUILDS == len(row["ratio_builds"])
    for b in row["builds"]:
        assert set(b["ns"]) == {fused.FUSED, *fused.WHOLE_BODY_TERMS}
        assert b["max_rel_diff"] <= fused.AGREE
        assert b["ratio_p10"] <= b["ratio"] <= b["ratio_p90"]
        assert all(ns > 0 for ns in b["ns"].values()) and b["in_turn_ns"] > 0
    assert "fused" in fused.summary(row) and "| biped |" in "\n".join(fused.markdown({"fused": {"biped": row}}))


def test_a_harness_fed_other_states_is_refused(biped, monkeypatch) -> None:
    """A template that gave the separate functions other inputs than the fused one would time something
    else: the first state's outputs catch it."""
    manifest, sampler = biped
    exe = fused.build("biped", manifest, sampler)[0]
    real = fused.native.subprocess.run

    def shifted(cmd, **kw):
        proc = real(cmd, **kw)
        res = json.loads(proc.stdout)
        res["first_state"]["mass_matrix"][0] += 1.0
        proc.stdout = json.dumps(res)
        return proc

    monkeypatch.setattr(fused.native.subprocess, "run", shifted)
    with pytest.raises(fused.FusedError, match="disagree"):
        fused._one(exe, 5, 1000)


def test_a_model_without_the_fused_function_is_not_applicable() -> None:
    assert not fused.applicable(read_manifest("sixtrack"))
    assert not fused.applicable(None)
