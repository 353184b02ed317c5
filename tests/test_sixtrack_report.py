"""The six-track report: the spread over start offsets (runs, fingerprint, table), the lap bound, the figures."""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from pathlib import Path

import pytest

from codegen.targets import host
from sim.sixtrack import figures, report, spread
from sim.sixtrack import run as runner


def _metrics(com: float, slip: float, time_s: float, flip: float = 0.02, flat: float | None = None) -> dict:
    return {
        "crossed": True,
        "tipped": False,
        "time_s": time_s,
        "mean_flipper_err_m": flip,
        "mean_com_err_m": com,
        "max_slip_norm_m": slip,
        "flat_flipper_err_max_m": flat,
    }


def tipped(m: dict) -> dict:
    return m | {"crossed": False, "tipped": True}


def _summary(fp: str) -> dict:
    """Two offsets: at -2 every claim holds but the single step's slip compensation (no change); at +2
    the circuit's slip compensation and the s-curve bound fail."""
    circuit = {
        "unified": {"-2": _metrics(0.030, 0.058, 60.0), "+2": _metrics(0.030, 0.060, 60.0)},
        "unified-noslip": {"-2": _metrics(0.031, 0.060, 60.0), "+2": _metrics(0.031, 0.059, 60.0)},
        "decoupled": {"-2": _metrics(0.040, 0.090, 70.0), "+2": _metrics(0.040, 0.090, 70.0)},
        "manual": {"-2": _metrics(0.140, 0.100, 100.0), "+2": _metrics(0.140, 0.100, 100.0)},
    }
    return {
        "fingerprint": fp,
        "offsets_mm": [-2.0, 2.0],
        "runs": {
            "circuit": circuit,
            "s-curve": {
                "unified": {"-2": _metrics(0.1, 0.1, 100.0, flat=0.017), "+2": _metrics(0.1, 0.1, 100.0, flat=0.021)},
                "unified-noslip": {"-2": _metrics(0.1, 0.15, 100.0), "+2": _metrics(0.1, 0.125, 100.0)},
            },
            "single-step": {
                "unified": {"-2": _metrics(0.06, 0.03, 50.0, 0.028), "+2": tipped(_metrics(0.06, 0.03, 50.0, 0.0285))},
                "unified-noslip": {"-2": _metrics(0.06, 0.03, 50.0), "+2": _metrics(0.06, 0.04, 50.0)},
            },
        },
    }


def _write(out: Path, summary: dict) -> None:
    (out / spread.FOLDER).mkdir(parents=True)
    (out / spread.FOLDER / "summary.json").write_text(json.dumps(summary))


def test_the_claims_are_counted_offset_by_offset(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "fingerprint", lambda: "abc")
    _write(tmp_path, _summary("abc"))
    claims = report.spread_claims(_summary("abc")["runs"], "-2")
    assert claims["com_vs_decoupled"] == pytest.approx(25.0)
    assert claims["time_vs_manual"] == pytest.approx(40.0)
    assert claims["slip_comp_circuit"] == pytest.approx(100 * (0.060 - 0.058) / 0.060)
    assert claims["slip_comp_s-curve"] == pytest.approx(100 * (0.15 - 0.1) / 0.15)
    assert report.spread_claims(_summary("abc")["runs"], "+2")["slip_comp_circuit"] < 0
    text = "\n".join(report.spread_lines(tmp_path))
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert rows[1] == "| -2 | 25.0 / 78.6 | 35.6 / 42.0 | 14.3 / 40.0 | 3.3 / 33.3 / 0.0 | 0.0170 | 0.0280 |"
    assert rows[2] == "| +2 | 25.0 / 78.6 | 33.3 / 40.0 | 14.3 / 40.0 | -1.7 / 20.0 / 25.0 | 0.0210 | 0.0285 |"
    # the margins held at both offsets; slip compensation: circuit 1/2, s-curve 2/2, single step 1/2
    assert rows[-1] == "| held at | 2/2 / 2/2 | 2/2 / 2/2 | 2/2 / 2/2 | 1/2 / 2/2 / 1/2 | 1/2 | 2/2 |"
    assert "crossed every course without tipping at 1/2 offsets" in text  # the single step tipped at +2
    assert "worst slip window" not in text  # a summary without the windows says nothing of them


def _circuit_text(out: Path, key: str, by_ctrl: dict[str, tuple]) -> str:
    """The spread's report lines, written to ``out``, for :func:`_summary` with the circuit runs'
    ``key`` set, per controller, to its values at offsets -2 and +2."""
    summary = _summary("abc")
    circuit = summary["runs"]["circuit"]
    for ctrl, values in by_ctrl.items():
        for offset, v in zip(("-2", "+2"), values, strict=True):
            circuit[ctrl][offset][key] = v
    _write(out, summary)
    return "\n".join(report.spread_lines(out))


def test_the_spread_counts_where_the_circuits_worst_slip_was_the_flippers(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "fingerprint", lambda: "abc")

    def window(scrub: float) -> dict:
        return {"t_end_s": 48.4, "slip_norm_m": 0.06, "scrub_norm_m": scrub}

    text = _circuit_text(
        tmp_path,
        "worst_slip_window",
        {"unified": (window(0.04), window(0.02)), "unified-noslip": (window(0.01), window(0.02))},
    )
    assert "mostly the flippers' scrub at 1/2 offsets for unified and 0/2 offsets for unified-noslip." in text


def test_the_spread_counts_where_compensation_lowered_the_slip_with_the_flippers_still(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "fingerprint", lambda: "abc")
    key = "max_slip_norm_still_m"
    text = _circuit_text(tmp_path / "both", key, {"unified": (0.024, 0.030), "unified-noslip": (0.025, 0.024)})
    assert "slip compensation lowered the circuit's max slip norm at 1/2 offsets (-25.0 to +4.0 %)." in text
    # flippers scrubbing in every window of one run: that offset is not counted
    text = _circuit_text(tmp_path / "one", key, {"unified": (0.024, None), "unified-noslip": (0.025, 0.024)})
    assert "max slip norm at 1/1 offsets (+4.0 to +4.0 %)." in text
    text = _circuit_text(tmp_path / "none", "other", {})  # a summary from before the metric
    assert "| held at |" in text and "flippers were still" not in text


def test_a_spread_of_other_code_or_none_is_not_shown(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "fingerprint", lambda: "abc")
    assert "Not measured: run `roughgen sim sixtrack-spread`" in "\n".join(report.spread_lines(tmp_path))
    _write(tmp_path, _summary("old"))
    text = "\n".join(report.spread_lines(tmp_path))
    assert "Measured for code other than this" in text and "| held at |" not in text


def test_the_fingerprint_follows_what_the_runs_import(tmp_path, monkeypatch):
    """A tiny installation: the spread imports the run, the run a model module; the report is imported
    by nothing the runs import. Only what the runs reach changes the fingerprint."""
    files = {
        "sim/__init__.py": "",
        "sim/sixtrack/__init__.py": "",
        "sim/sixtrack/spread.py": "from sim.sixtrack import run\n",
        "sim/sixtrack/run.py": "def go():\n    from models.sixtrack.kin import f\n",
        "sim/sixtrack/report.py": "import sim.sixtrack.spread\n",
        "sim/sixtrack/tune.json": "{}",
        "models/__init__.py": "",
        "models/sixtrack/__init__.py": "",
        "models/sixtrack/kin.py": "f = 1\n",
        "models/sixtrack/params.toml": "[a]\nb = 1\n",
        "generated/sixtrack/sixtrack_ctrl.c": "int x;\n",
        "pyproject.toml": "pins",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    first = spread.fingerprint(tmp_path)
    (tmp_path / "sim/sixtrack/report.py").write_text("a new table")
    assert spread.fingerprint(tmp_path) == first  # the report's code does not change a run
    for rel in (
        "models/sixtrack/kin.py",
        "models/sixtrack/params.toml",
        "sim/sixtrack/tune.json",
        "generated/sixtrack/sixtrack_ctrl.c",
        "pyproject.toml",
    ):
        (tmp_path / rel).write_text(files[rel] + "\n# changed\n")
        assert spread.fingerprint(tmp_path) != first, rel
        (tmp_path / rel).write_text(files[rel])
        assert spread.fingerprint(tmp_path) == first
    monkeypatch.setattr(host, "CFLAGS", [*host.CFLAGS, "-ffast-math"])
    assert spread.fingerprint(tmp_path) != first  # the compiler flags are part of it


def test_the_campaign_covers_every_claims_run_at_every_offset(monkeypatch):
    monkeypatch.setattr(spread, "load_library", lambda: None)
    c = spread.campaign(offsets=(-1.0, 3.0))
    expected = {(s, spread.variant(ctrl, mm)) for s, ctrls in spread.RUNS.items() for ctrl in ctrls for mm in (-1, 3)}
    assert set(c.pairs) == expected and len(c.pairs) == len(expected)
    assert spread.variant("unified-noslip", -1.0) == "unified-noslip@-1"
    assert spread._parse("unified-noslip@-1") == ("unified-noslip", -1.0)
    assert max(c.pairs, key=lambda sv: c.cost(*sv))[0] == "circuit"  # the longest route first
    for bad in ((), (math.nan,), (500.0,)):
        with pytest.raises(ValueError, match="start offsets must be a few finite millimetres"):
            spread.campaign(offsets=bad)


def test_the_campaign_writes_its_runs_by_course_controller_and_offset(tmp_path, monkeypatch):
    monkeypatch.setattr(spread, "load_library", lambda: None)
    monkeypatch.setattr(spread, "fingerprint", lambda: "code")
    c = spread.campaign(offsets=(-1.0, 3.0), out_root=tmp_path)
    results: dict[str, dict] = {}
    for s, v in c.pairs:
        results.setdefault(s, {})[v] = {"run": f"{s}/{v}"}
    assert c.finish is not None
    summary = c.finish(results)
    assert json.loads((tmp_path / spread.FOLDER / "summary.json").read_text()) == summary
    assert summary["fingerprint"] == "code" and summary["offsets_mm"] == [-1.0, 3.0]
    assert summary["runs"]["circuit"]["manual"]["+3"] == {"run": "circuit/manual@+3"}
    assert set(summary["runs"]["s-curve"]) == {"unified", "unified-noslip"}


def test_a_run_starts_where_its_offset_puts_it(monkeypatch):
    seen = {}

    def fake_run(scn, controller, lib):
        seen["start"], seen["controller"] = scn.start, controller
        window = {"t_end_s": 1.0, "slip_norm_m": 0.1, "scrub_norm_m": 0.0}
        return _metrics(0.1, 0.1, 10.0) | {"worst_slip_window": window, "max_slip_norm_still_m": 0.1, "extra": 1}, None

    monkeypatch.setattr(spread, "run", fake_run)
    kept = spread.run_one("s-curve", "decoupled@+4")
    x, y, yaw = seen["start"]
    x0, y0, yaw0 = report.SCENARIOS["s-curve"].start
    assert seen["controller"] == "decoupled" and yaw == yaw0
    assert (x - x0, y - y0) == pytest.approx((0.004 * math.cos(yaw0), 0.004 * math.sin(yaw0)))
    assert set(kept) == set(spread.KEPT)


def test_the_spread_runs_on_its_own(capsys):
    from roughgen.cli import main

    assert main(["sim", "sixtrack-spread", "sixtrack-trench"]) == 2
    assert "sixtrack-spread runs on its own" in capsys.readouterr().err
    assert main(["sim", "sixtrack-spread", "--controller", "unified"]) == 2
    assert "--controller does not apply" in capsys.readouterr().err


def test_the_lap_time_bound_is_the_route_at_the_belt_limit():
    """Straight: length over the belt limit; on a circle of radius R the outer belt's 1 + B / 2R."""
    import numpy as np

    from models.sixtrack.params import load_params
    from sim.sixtrack.planner import Plan
    from sim.terrain import Terrain

    p = load_params()
    flat = Terrain((), (-8.0, 30.0, -8.0, 8.0)).height_map()
    straight = Plan(p, flat, np.array([[0.0, 0.0], [20.0, 0.0]]))
    assert report.lap_time_bound_s(straight) == pytest.approx(straight.length / p.v_track_max, rel=1e-6)
    r = 5.0
    a = np.linspace(0.0, np.pi, 200)
    arc = Plan(p, flat, np.column_stack([r * np.sin(a), r - r * np.cos(a)]))
    inner = slice(len(arc.s) // 4, 3 * len(arc.s) // 4)  # away from the ends, where the route is eased
    kappa = np.abs(np.gradient(arc.psi, arc.s))[inner]
    assert np.median(kappa) == pytest.approx(1 / r, rel=0.02)
    expected = arc.length * (1 + p.B / (2 * r)) / p.v_track_max
    assert report.lap_time_bound_s(arc) == pytest.approx(expected, rel=0.02)
    # on a machine with twice the limit, half the time (what the faster machines' lines rely on)
    fast = Plan(replace(p, v_track_max=2 * p.v_track_max), flat, np.column_stack([r * np.sin(a), r - r * np.cos(a)]))
    assert report.lap_time_bound_s(fast) == pytest.approx(report.lap_time_bound_s(arc) / 2, rel=1e-9)


def test_the_faster_machines_laps_stand_beside_their_own_lap_bounds():
    """The bound at the model's limit scaled to each machine's; the room is how much faster than the
    tracker a lap at that bound would be; the verdict compares the most room with the paper's margin."""
    runs = {
        "1.2": {"circuit": {"crossed": False, "time_s": 99.0}, "trench": {"crossed": True}},
        "1.6": {"circuit": {"crossed": True, "time_s": 36.0}, "trench": {"crossed": True}},
    }
    tune = {"faster": {"lookahead": 1.2, "grid": [1.2, 1.6], "runs": runs}}
    text = "\n".join(report.faster_lines(tune, 66.0, 0.8))
    assert "(look-ahead 1.2 m): 1.2 m/s: 1/2 courses crossed; " in text  # no lap, so no bound beside it
    assert "1.6 m/s: 2/2 courses crossed, circuit 36.0 s against a bound of 33.0 s (8.3 % room)" in text
    assert "would beat it by at most 8.3 % on any of these machines, under the paper's 9.3 % margin" in text
    runs["1.6"]["circuit"]["time_s"] = 40.0  # 17.5 % room
    assert "there is room for the paper's 9.3 % margin" in "\n".join(report.faster_lines(tune, 66.0, 0.8))
    runs["1.6"]["circuit"]["crossed"] = False
    assert "on no faster machine did the tracker lap" in "\n".join(report.faster_lines(tune, 66.0, 0.8))
    assert report.faster_lines({"grid": [0.5]}, 66.0, 0.8) == report.faster_lines(None, 66.0, 0.8) == []


def test_the_report_embeds_the_unified_runs_figures_that_exist(tmp_path):
    (tmp_path / "sixtrack-trench" / "unified").mkdir(parents=True)
    (tmp_path / "sixtrack-trench" / "unified" / "errors.png").write_bytes(b"png")
    text = "\n".join(report.figure_lines(tmp_path, ["trench", "circuit"]))
    assert "trench, error norms (compare the paper's Figure 13):" in text
    assert "![trench error norms](sixtrack-trench/unified/errors.png)" in text
    assert "snapshots](" not in text and "circuit" not in text.split("obstacles).")[1]


def test_a_baseline_faster_than_the_lap_bound_is_said_to_cut_the_bends(tmp_path):
    bound = report.lap_time_bound_s(report.plan_for(report.SCENARIOS["circuit"]))
    runs = {c: _metrics(0.05, 0.08, bound + 10.0) for c in ("unified", "manual")} | {
        "decoupled": _metrics(0.1, 0.1, bound - 1.0)
    }
    for m in runs.values():
        m.update(max_flipper_err_m={"front": 0.1, "middle": 0.1, "rear": 0.1}, v_max=0.8, w_max=0.2, ticks=1)
        m.update(deadline_misses=0, max_skid_norm_m=0.05)
    (tmp_path / "sixtrack-circuit").mkdir()
    (tmp_path / "sixtrack-circuit" / "summary.json").write_text(json.dumps(runs))
    text = "\n".join(report.section(tmp_path))
    assert f"took {bound - 1.0:.1f} s, under the bound: it cut the route's bends short." in text


def test_the_worst_slip_windows_say_whether_the_flippers_or_the_belts_slipped():
    """One row per course with both runs' worst windows; the cause column follows the scrub's share
    (at least half the slip: the flippers'); a course without windows (older metrics) has no row."""

    def win(t: float, slip: float, scrub: float) -> dict:
        return {"worst_slip_window": {"t_end_s": t, "slip_norm_m": slip, "scrub_norm_m": scrub}}

    runs = {
        "circuit": {
            "unified": win(48.4, 0.058, 0.107) | {"max_slip_norm_still_m": 0.0262},
            "unified-noslip": win(48.4, 0.058, 0.028) | {"max_slip_norm_still_m": 0.0249},
        },
        "s-curve": {"unified": win(1.9, 0.127, 0.005), "unified-noslip": win(5.2, 0.191, 0.008)},
        "single-step": {"unified": {}, "unified-noslip": win(12.1, 0.039, 0.013)},
    }
    lines = report.scrub_lines(runs)
    rows = [x for x in lines if x.startswith("| ") and not x.startswith("| course")]
    assert rows == [
        "| circuit | 48.4 / 48.4 | 0.0580 / 0.0580 | 0.1070 / 0.0280 | 0.0262 / 0.0249 | flippers / belts |",
        "| s-curve | 1.9 / 5.2 | 0.1270 / 0.1910 | 0.0050 / 0.0080 | - / - | belts / belts |",  # older metrics
    ]
    assert report.scrub_lines({"single-step": runs["single-step"]}) == []


def test_report_section_puts_the_paper_margins_beside_the_runs(tmp_path, monkeypatch):
    """The report's six-track section: the margins over both baselines come from the circuit's runs,
    slip compensation on vs off, the tune's tables and choices beside the values the runs used, and
    the S-curve's settling and the fitted ICR beside the plan's."""
    from sim.sixtrack import report

    def course(crossed: bool, com: float) -> dict:
        return {"crossed": crossed, "mean_com_err_m": com}

    tune_file = tmp_path / "tune.json"
    tune_file.write_text(
        json.dumps(
            {
                "grid": [0.5, 0.75],
                "rule": "speed rule",
                "runs": {
                    "decoupled": {"0.5": {"circuit": course(True, 0.2)}, "0.75": {"circuit": course(True, 0.3)}},
                    "manual": {"0.5": {"circuit": course(True, 0.3)}, "0.75": {"circuit": course(False, 0.9)}},
                },
                "chosen_speed": {"decoupled": 0.75, "manual": 0.5},
                "lookahead": {
                    "speed": 0.75,
                    "grid": [0.65, 1.5],
                    "rule": "look-ahead rule",
                    "runs": {
                        "0.65": {"circuit": course(True, 0.1), "trench": course(True, 0.02)},
                        "1.5": {"circuit": course(True, 0.3), "trench": course(False, 0.5)},
                    },
                    "chosen": 0.65,
                },
                "faster": {
                    "lookahead": 0.65,
                    "grid": [1.6],
                    "runs": {"1.6": {"circuit": course(True, 0.4) | {"time_s": 10.0}}},
                },
            }
        )
    )
    monkeypatch.setattr(figures, "RESULT", tune_file)

    def metrics(com: float, slip: float, time_s: float, **extra: object) -> dict:
        base = {
            "crossed": True,
            "tipped": False,
            "time_s": time_s,
            "mean_flipper_err_m": 0.02,
            "max_flipper_err_m": {"front": 0.1, "middle": 0.1, "rear": 0.1},
            "mean_com_err_m": com,
            "max_slip_norm_m": slip,
            "max_skid_norm_m": 0.05,
            "v_max": 0.7,
            "w_max": 0.2,
            "ticks": 100,
            "deadline_misses": 0,
            "max_roll_deg": 3.0,
            "converged_s": 11.0,
            "settled_s": 20.0,
            "flat_flipper_err_mean_m": 0.006,
            "flat_flipper_err_max_m": 0.0197,
            "icr_ahead_m": None,
        }
        return base | extra

    runs = {
        "circuit": {
            "unified": metrics(
                0.05,
                0.08,
                90.0,
                icr_ahead_m=0.18,
                plan_icr_ahead_m=0.16,
                load_share={"front": 0.4, "middle": 0.1, "rear": 0.5},
            ),
            "unified-noslip": metrics(0.06, 0.10, 90.0),
            "decoupled": metrics(0.10, 0.16, 100.0, speed_mps=0.75, lookahead_m=0.65),
            "manual": metrics(0.20, 0.32, 120.0, speed_mps=0.5),
        },
        "s-curve": {"unified": metrics(0.05, 0.1, 100.0), "unified-noslip": metrics(0.05, 0.125, 100.0)},
        "single-step": {"unified": metrics(0.02, 0.05, 50.0), "unified-noslip": metrics(0.02, 0.04, 50.0)},
        "trench": {"unified": metrics(0.01, 0.02, 30.0)},  # no ``unified-noslip`` run: left out
    }
    for name, by_ctrl in runs.items():
        (tmp_path / f"sixtrack-{name}").mkdir()
        (tmp_path / f"sixtrack-{name}" / "summary.json").write_text(json.dumps(by_ctrl))
    text = "\n".join(report.section(tmp_path))
    assert "| mean CoM error | 13.5 % / 40.7 % | 50.0 % / 75.0 % |" in text
    assert "| max slip norm | 19.9 % / 34.6 % | 50.0 % / 75.0 % |" in text
    assert "| crossing time | 9.3 % / 21.3 % | 10.0 % / 25.0 % |" in text
    from sim.sixtrack.report import lap_time_bound_s

    bound = lap_time_bound_s(runner.plan_for(runner.scenario("circuit")))
    decoupled_s = runs["circuit"]["decoupled"]["time_s"]
    assert f"lap this route in under {bound:.1f} s" in text and f"took {decoupled_s:.1f} s" in text
    assert f"more than {100 * (decoupled_s - bound) / decoupled_s:.1f} % faster than it" in text
    assert "faster machines (look-ahead 0.65 m): 1.6 m/s: 1/1 courses crossed, circuit 10.0 s against" in text
    assert "max slip norm 0.0800 vs 0.1000 m (20.0 % lower)" in text
    assert (
        "every course (unified vs unified-noslip, max slip norm): s-curve 0.1000 vs 0.1250 m (20.0 % lower); "
        "single-step 0.0500 vs 0.0400 m (25.0 % higher); circuit 0.0800 vs 0.1000 m (20.0 % lower)." in text
    )
    assert "front / middle / rear tracks): unified 0.40 / 0.10 / 0.50." in text  # the others have no shares
    assert "settled (all flipper errors < 0.02 m for 1 s) at t = 20.0 s" in text and "max 0.0197 m" in text
    assert "| 0.75 | 1/1 courses | 0/1 courses |" in text
    assert "look-ahead, at 0.75 m/s (look-ahead rule):" in text
    assert "| 0.65 | 2/2 | 0.060 | 0.100 |" in text and "| 1.5 | 1/2 | 0.400 | 0.300 |" in text
    assert (
        "Chosen by the tuning: decoupled 0.75 m/s, manual 0.5 m/s, decoupled look-ahead 0.65 m; "
        "used in the runs above: decoupled 0.75 m/s, manual 0.5 m/s, decoupled look-ahead 0.65 m." in text
    )
    # the whole text, once: the template's words and layout (accept a change with `make test-update`)
    golden = Path(__file__).parent / "golden" / "sixtrack_section.md"
    if os.environ.get("ROUGHGEN_UPDATE_GOLDEN") == "1":
        golden.write_text(text)
    if text != golden.read_text():
        (Path(os.environ.get("TMPDIR", "/tmp")) / "sixtrack_section.got.md").write_text(text)
    assert text == golden.read_text(), f"the section differs from {golden}: `make test-update` accepts it"
    assert "circuit 0.18 m (plan 0.16 m)" in text and "s-curve" not in text.split("Skid-steer")[1]


def _front_row(controller: str, speed: float, time: float, com: float, slip: float, **over) -> dict:
    row = {"controller": controller, "speed_mps": speed, "time_s": time, "mean_com_err_m": com}
    row.update(max_slip_norm_m=slip, crossed=True, tipped=False)
    row.update(over)
    return row


def test_the_front_verdict_needs_time_com_and_slip_together():
    """A decoupled crossing counts as dominated only by a unified crossing that is at most 5 % slower
    and better on both errors; a tipped or stalled unified run dominates nothing."""
    dec = _front_row("decoupled", 0.8, 20.0, 0.05, 0.10)
    cases = {
        "by unified at 0.6": _front_row("unified", 0.6, 20.9, 0.04, 0.09),  # 4.5 % slower: still in
        "by none": _front_row("unified", 0.6, 21.1, 0.04, 0.09),  # too slow
    }
    for want, uni in cases.items():
        (line,) = report.front_verdict([dec, uni])
        assert f"0.8 m/s {want}" in line
    for worse in ({"mean_com_err_m": 0.05}, {"max_slip_norm_m": 0.10}, {"tipped": True}, {"crossed": False}):
        uni = _front_row("unified", 0.6, 19.0, 0.04, 0.09, **worse)
        assert "0.8 m/s by none" in report.front_verdict([dec, uni, _front_row("unified", 0.3, 60.0, 0.01, 0.01)])[0]
    (line,) = report.front_verdict([dec, _front_row("unified", 0.8, 21.2, 0.04, 0.09)])
    assert "1/1" not in line and "1.060x (not held" in line
    (line,) = report.front_verdict([dec, _front_row("unified", 0.8, 20.6, 0.04, 0.09)])
    assert "1/1" in line and "1.030x (held" in line
    assert "never crossed" in report.front_verdict([dec, _front_row("unified", 0.8, 20.0, 0.0, 0.0, crossed=False)])[0]
