"""The baselines' speed tune: its rule, and the result the runs use."""

from __future__ import annotations

import json

import pytest

from sim.sixtrack import tune
from sim.sixtrack.run import baseline_speed


def _table(crossed: dict[float, list[bool]]) -> dict[str, dict]:
    return {f"{v:g}": {f"c{i}": {"crossed": c} for i, c in enumerate(cs)} for v, cs in crossed.items()}


def test_the_rule_is_most_courses_then_the_fastest():
    assert tune.choose(_table({0.3: [True, True], 0.5: [True, True], 0.7: [True, False]})) == 0.5
    assert tune.choose(_table({0.3: [True, False], 0.5: [False, True]})) == 0.5
    assert tune.choose(_table({0.3: [False, False]})) is None


def test_the_runs_use_the_kept_result_and_it_follows_the_rule():
    result = json.loads(tune.RESULT.read_text())
    assert {c: baseline_speed(c) for c in tune.BASELINES} == {c: result["chosen_speed"][c] for c in tune.BASELINES}
    assert baseline_speed("decoupled", 0.3) == 0.3 and baseline_speed("unified") is None
    for c in tune.BASELINES:
        assert tune.choose(result["runs"][c]) == result["chosen_speed"][c]
        assert set(result["runs"][c]) == {f"{v:g}" for v in result["grid"]}


def test_a_missing_or_incomplete_result_says_how_to_make_one(tmp_path):
    with pytest.raises(RuntimeError, match="sixtrack-tune"):
        tune.chosen_speeds(tmp_path / "none.json")
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"chosen_speed": {"decoupled": 0.5, "manual": None}}))
    with pytest.raises(RuntimeError, match="manual"):
        tune.chosen_speeds(partial)
