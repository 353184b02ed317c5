"""Helpers the three robots' simulations share: the campaign runner and the contact models' cross product."""

from __future__ import annotations

import json
from functools import partial

import numpy as np

from sim.campaign import Campaign, run_campaigns
from sim.world import cross


def _echo(scenario: str, variant: str) -> dict:
    return {"run": f"{scenario}/{variant}"}


def _tagged(tag: str, scenario: str, variant: str) -> dict:
    return {"run": f"{tag}:{scenario}/{variant}"}


def test_longest_runs_start_first_and_results_keep_their_keys():
    calls: list[str] = []

    def fn(s: str, v: str) -> dict:
        calls.append(f"{s}/{v}")
        return _echo(s, v)

    pairs = [("a", "x"), ("a", "y"), ("b", "x"), ("c", "x")]
    length = {"a": 1.0, "b": 3.0, "c": 2.0}
    (results,) = run_campaigns([Campaign("r", fn, pairs, cost=lambda s, _v: length[s])], jobs=1)
    assert calls == ["b/x", "c/x", "a/x", "a/y"]  # by cost, and in the given order among equals
    assert results == {
        "a": {"x": {"run": "a/x"}, "y": {"run": "a/y"}},
        "b": {"x": {"run": "b/x"}},
        "c": {"x": {"run": "c/x"}},
    }
    in_workers = run_campaigns([Campaign("r", _echo, pairs, cost=lambda s, _v: length[s])], jobs=2)
    assert in_workers == [results]


def test_several_robots_share_one_pool_and_each_finishes_with_its_own_runs():
    """The campaigns' runs go out in the order given, each campaign's longest first; each ``finish``
    sees only its own campaign's results, and the results come back in the campaigns' order."""
    calls: list[str] = []

    def fn(tag: str):
        def run(s: str, v: str) -> dict:
            calls.append(f"{tag}:{s}/{v}")
            return _tagged(tag, s, v)

        return run

    first = Campaign("first", fn("1"), [("a", "x"), ("b", "x")], cost=lambda s, _v: float(s == "b"))
    second = Campaign("second", fn("2"), [("a", "x"), ("a", "y")], finish=lambda r: sorted(r["a"]))
    assert run_campaigns([first, second], jobs=1) == [
        {"a": {"x": {"run": "1:a/x"}}, "b": {"x": {"run": "1:b/x"}}},
        ["x", "y"],
    ]
    assert calls == ["1:b/x", "1:a/x", "2:a/x", "2:a/y"]
    parallel = [
        Campaign("first", partial(_tagged, "1"), first.pairs, cost=first.cost),
        Campaign("second", partial(_tagged, "2"), second.pairs, finish=second.finish),
    ]
    assert run_campaigns(parallel, jobs=2) == run_campaigns([first, second], jobs=1)


def test_sim_names_go_to_their_robots_in_order_once_each():
    from roughgen.cli import sim_scenarios
    from sim.biped.campaign import NAMES as BIPED
    from sim.rover.scenarios import NAMES as ROVER
    from sim.sixtrack.scenarios import SCENARIOS

    every = {"sixtrack": list(SCENARIOS), "rover": list(ROVER), "biped": list(BIPED)}
    assert sim_scenarios(["all"]) == every
    assert list(sim_scenarios(["all"])) == ["sixtrack", "rover", "biped"]
    assert sim_scenarios(["biped-push", "sixtrack-trench", "biped-all", "sixtrack-trench"]) == {
        "biped": ["push", *(n for n in BIPED if n != "push")],
        "sixtrack": ["trench"],
    }


def test_sim_takes_several_robots_in_one_call_and_names_what_it_cannot_run(capsys):
    """Unknown names and options that fit only one robot fail before any run starts."""
    from roughgen.cli import main

    assert main(["sim", "rover-moon", "biped-walk"]) == 2
    assert "unknown scenario 'rover-moon' (known: rover-circles4" in capsys.readouterr().err
    assert main(["sim", "moon"]) == 2
    err = capsys.readouterr().err
    assert "sixtrack-circuit" in err and "rover-traverse" in err and "biped-push-max" in err and ", all)" in err
    assert main(["sim", "all", "--controller", "unified"]) == 2
    assert "--controller names one robot's controllers" in capsys.readouterr().err
    assert main(["sim", "sixtrack-tune", "rover-all"]) == 2
    assert "sixtrack-tune runs on its own" in capsys.readouterr().err
    assert main(["sim", "sixtrack-tune", "--controller", "unified"]) == 2
    assert "sixtrack-tune runs its own controllers" in capsys.readouterr().err
    assert main(["sim", "biped-walk", "--controller", "wbc"]) == 2
    assert "--controller does not apply" in capsys.readouterr().err
    # each robot's campaign names the controllers it knows, before it builds anything
    assert main(["sim", "rover-circles4", "--controller", "joystick"]) == 2
    assert "unknown variant 'joystick' (known: adaptive" in capsys.readouterr().err
    assert main(["sim", "sixtrack-trench", "--controller", "joystick"]) == 2
    assert "unknown controller 'joystick' (known: unified" in capsys.readouterr().err


def test_cross_gives_np_cross_bit_for_bit():
    rng = np.random.default_rng(7)
    for _ in range(200):
        scale = 10.0 ** rng.uniform(-6, 6)
        n = int(rng.integers(1, 20))
        for a, b in (
            (rng.normal(size=3) * scale, rng.normal(size=3)),
            (rng.normal(size=(n, 3)) * scale, rng.normal(size=(n, 3))),
            (rng.normal(size=3), rng.normal(size=(n, 3)) * scale),
            (rng.normal(size=(n, 3)), rng.normal(size=3) * scale),
        ):
            assert np.array_equal(cross(a, b), np.cross(a, b))
    assert cross([0, 0, 2], [1, 2, 3]).dtype == np.float64


def test_sim_reports_each_robot_and_fails_if_any_robot_failed(capsys, monkeypatch):
    """The verdicts of a call over several robots: one JSON object per robot, exit status 3 if any failed."""
    from roughgen import cli
    from sim import robots
    from sim.campaign import SimRobot

    def fake(robot: str, bad: bool) -> SimRobot:
        def plan(names: list[str], _controllers: list[str], _snapshots: bool) -> Campaign:
            return Campaign(robot, _echo, [(n, "v") for n in names])

        def verdict(results: dict) -> tuple[dict, list[str]]:
            shown = {s: sorted(r) for s, r in results.items()}
            return shown, [f"{robot} failed"] if bad else []

        real = robots.ROBOTS[robot]
        return SimRobot(robot, real.scenarios, real.controllers, plan, verdict, real.section)

    monkeypatch.setattr(robots, "ROBOTS", {"sixtrack": fake("sixtrack", False), "rover": fake("rover", True)})
    assert cli.main(["sim", "sixtrack-trench", "rover-circles4", "--jobs", "1"]) == 3
    out = capsys.readouterr()
    shown = [json.loads(block) for block in out.out.replace("}\n{", "}\n\0{").split("\0")]
    assert shown == [{"sixtrack": {"trench": ["v"]}}, {"rover": {"circles4": ["v"]}}]
    assert "roughgen: rover failed" in out.err and "sixtrack failed" not in out.err
    monkeypatch.setattr(robots, "ROBOTS", {"sixtrack": fake("sixtrack", False)})
    assert cli.main(["sim", "sixtrack-trench", "--jobs", "1"]) == 0
    assert json.loads(capsys.readouterr().out) == {"trench": ["v"]}  # one robot: its own object, as before
