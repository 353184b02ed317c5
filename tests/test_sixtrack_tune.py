"""The baselines' tune (speeds, then the decoupled tracker's look-ahead): its rules, and the result the runs use."""

from __future__ import annotations

import json

import pytest

from sim.sixtrack import tune
from sim.sixtrack.run import baseline_speed, tracker_lookahead


def _table(crossed: dict[float, list[bool]]) -> dict[str, dict]:
    return {f"{v:g}": {f"c{i}": {"crossed": c} for i, c in enumerate(cs)} for v, cs in crossed.items()}


def test_the_rule_is_most_courses_then_the_fastest():
    assert tune.choose(_table({0.3: [True, True], 0.5: [True, True], 0.7: [True, False]})) == 0.5
    assert tune.choose(_table({0.3: [True, False], 0.5: [False, True]})) == 0.5
    assert tune.choose(_table({0.3: [False, False]})) is None


def _la_table(rows: dict[float, list[tuple[bool, float]]]) -> dict[str, dict]:
    return {
        f"{la:g}": {f"c{i}": {"crossed": c, "mean_com_err_m": e} for i, (c, e) in enumerate(cs)}
        for la, cs in rows.items()
    }


def test_the_lookahead_rule_is_most_courses_then_the_lowest_mean_com_error():
    assert tune.choose_lookahead(_la_table({0.5: [(True, 0.3), (True, 0.1)], 1.0: [(True, 0.1), (True, 0.2)]})) == 1.0
    # a look-ahead that loses a course loses, however well it tracks the others
    assert tune.choose_lookahead(_la_table({0.5: [(True, 0.01), (False, 0.9)], 1.5: [(True, 0.3), (True, 0.3)]})) == 1.5
    assert tune.choose_lookahead(_la_table({0.5: [(False, 0.1)]})) is None


def test_the_runs_use_the_kept_result_and_it_follows_the_rule():
    result = json.loads(tune.RESULT.read_text())
    assert {c: baseline_speed(c) for c in tune.BASELINES} == {c: result["chosen_speed"][c] for c in tune.BASELINES}
    assert baseline_speed("decoupled", 0.3) == 0.3 and baseline_speed("unified") is None
    for c in tune.BASELINES:
        assert tune.choose(result["runs"][c]) == result["chosen_speed"][c]
        assert set(result["runs"][c]) == {f"{v:g}" for v in result["grid"]}
    la = result["lookahead"]
    assert la["speed"] == result["chosen_speed"]["decoupled"]
    assert set(la["runs"]) == {f"{x:g}" for x in la["grid"]}
    assert tune.choose_lookahead(la["runs"]) == la["chosen"] == tracker_lookahead("decoupled")
    assert tracker_lookahead("decoupled", 0.7) == 0.7 and tracker_lookahead("manual") is None


def test_a_missing_or_incomplete_result_says_how_to_make_one(tmp_path):
    with pytest.raises(RuntimeError, match="sixtrack-tune"):
        tune.chosen_speeds(tmp_path / "none.json")
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"chosen_speed": {"decoupled": 0.5, "manual": None}}))
    with pytest.raises(RuntimeError, match="manual"):
        tune.chosen_speeds(partial)
    with pytest.raises(RuntimeError, match=r"look-ahead.*sixtrack-tune"):
        tune.chosen_lookahead(partial)  # a result from before the look-ahead stage
    partial.write_text(json.dumps({"lookahead": {"chosen": None}}))
    with pytest.raises(RuntimeError, match="no look-ahead chosen"):
        tune.chosen_lookahead(partial)
