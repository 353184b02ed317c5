"""The baselines' tune (speeds, the decoupled tracker's look-ahead, then faster machines): its rules, its
stages, and the result the runs use."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from base.errors import RoughgenError
from sim.sixtrack import tune, tuned
from sim.sixtrack.run import baseline_speed, plan_for, scenario, tracker_lookahead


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
    with pytest.raises(RoughgenError, match="sixtrack-tune"):
        tuned.chosen_speeds(tmp_path / "none.json")
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"chosen_speed": {"decoupled": 0.5, "manual": None}}))
    with pytest.raises(RoughgenError, match="manual"):
        tuned.chosen_speeds(partial)
    with pytest.raises(RoughgenError, match=r"look-ahead.*sixtrack-tune"):
        tuned.chosen_lookahead(partial)  # a result from before the look-ahead stage
    partial.write_text(json.dumps({"lookahead": {"chosen": None}}))
    with pytest.raises(RoughgenError, match="no look-ahead chosen"):
        tuned.chosen_lookahead(partial)


def _fake_run(course: str, controller: str, speed: float, lookahead: float | None, belt_max: float | None) -> dict:
    """Every setting crosses; ``time_s`` carries the belt limit the run was given (0: the model's) and
    ``mean_com_err_m`` the look-ahead, so the stages' tables show which runs they hold."""
    return {
        "crossed": True,
        "tipped": False,
        "time_s": belt_max or 0.0,
        "mean_com_err_m": abs((lookahead or 0.0) - 1.0),
        "max_slip_norm_m": speed,
    }


def test_the_last_stage_drives_the_tracker_at_the_limit_of_each_faster_machine(monkeypatch, tmp_path):
    monkeypatch.setattr(tune, "_one", _fake_run)  # the workers are forked: they see the stand-in
    out = tmp_path / "tune.json"
    result = tune.tune(["a", "b"], jobs=1, out=out, grid=(0.5, 0.8), lookahead_grid=(0.8, 1.0), faster=(1.2, 1.6))
    assert json.loads(out.read_text()) == result
    assert result["chosen_speed"] == {"decoupled": 0.8, "manual": 0.8}
    assert result["lookahead"]["chosen"] == 1.0
    faster = result["faster"]
    assert faster["lookahead"] == 1.0 and faster["grid"] == [1.2, 1.6]
    for b in (1.2, 1.6):
        for m in faster["runs"][f"{b:g}"].values():
            # at the faster machine's own limit, on that machine, with the chosen look-ahead
            assert (m["max_slip_norm_m"], m["time_s"], m["mean_com_err_m"]) == (b, b, 0.0)
    # the earlier stages ran on the model's machine
    assert all(m["time_s"] == 0.0 for by_course in result["runs"]["decoupled"].values() for m in by_course.values())


def test_a_run_on_a_faster_machine_is_faster():
    scn = scenario("trench")
    p = plan_for(scn).p
    assert plan_for(scn, replace(p, v_track_max=1.2)).p.v_track_max == 1.2
    # the decoupled tracker asked for 1.2 m/s over the trench course: the model's limit holds it back
    model = tune._one("trench", "decoupled", 1.2, 1.2, None)
    faster = tune._one("trench", "decoupled", 1.2, 1.2, 1.2)
    assert model["crossed"] and faster["crossed"]
    assert model["v_max"] < p.v_track_max + 0.15 < faster["v_max"]  # (down into the trench a little over)
    assert faster["time_s"] < 0.9 * model["time_s"]
