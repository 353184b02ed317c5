"""The step adjuster (``step_adjust``): the plan's own step when nothing pushes, the optimum of its
problem against a brute-force search, its limits kept, and a push answered by the step a person takes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from base.errors import BadValueError
from models.biped import load_params, load_step_params
from models.biped.step import StepAdjuster
from models.common.rbd import GRAVITY
from sim.biped.dcm import FOOT_LENGTH, Gait, Plan
from sim.biped.run import DT, lift_sooner, recovery_step, touch_down_sooner

P = load_step_params()
OMEGA = math.sqrt(GRAVITY / load_params().z_com)
STEP = StepAdjuster(OMEGA, P).function()
#: the problem with nothing left to the ankles (the step answers the whole deviation) ...
BARE = StepAdjuster(OMEGA, replace(P, ankle_x=0.0, ankle_y=0.0)).function()
#: ... and with an unbounded swing speed too: its solution is the minimiser over the box alone
FREE = StepAdjuster(OMEGA, replace(P, v_swing=1e9, ankle_x=0.0, ankle_y=0.0)).function()


def nominal_offset(omega: float, stance, dcm, t_left: float, u):
    """The DCM offset at touch-down of a plan whose DCM is ``dcm`` with ``t_left`` of single support
    left over the stance foot ``stance``, landing at ``u`` (the pendulum's own motion, in closed form)."""
    return stance + (dcm - stance) * math.exp(omega * t_left) - u


def _walk(dcm_push=(0.0, 0.0), elapsed: float = 0.3, psi: float = 0.0) -> dict:
    """Mid single support on the left foot, the right foot swinging to 0.3 m ahead, the DCM on the
    plan (plus ``dcm_push``), the walk's heading ``psi``."""
    c, s = math.cos(psi), math.sin(psi)
    turn = np.array([[c, -s], [s, c]])
    stance = np.array([0.6, 0.1])
    u_nom = stance + turn @ [0.3, -0.2]
    t_nom = 0.96 - elapsed
    dcm_plan = stance + turn @ [0.08, -0.04]
    b_nom = nominal_offset(OMEGA, stance, dcm_plan, t_nom, u_nom)
    swing = stance + turn @ [-0.3 + 0.6 * elapsed / 0.96, -0.2]
    return {
        "dcm": dcm_plan + turn @ np.asarray(dcm_push, dtype=float),
        "stance": stance,
        "swing": swing,
        "u_nom": u_nom,
        "b_nom": b_nom,
        "t_nom": t_nom,
        "elapsed": elapsed,
        "side": -1.0,
        "psi": psi,
    }


def _out(fn, x: dict) -> dict[str, np.ndarray]:
    return {k: np.array(v, dtype=float).ravel() for k, v in fn(**x).items()}


def _cost(x: dict, u: np.ndarray, tau: float) -> float:
    b = x["stance"] + (x["dcm"] - x["stance"]) * tau - u
    tau_n = math.exp(OMEGA * x["t_nom"])
    return float(
        P.w_step * np.sum((u - x["u_nom"]) ** 2)
        + P.w_offset * np.sum((b - x["b_nom"]) ** 2)
        + P.w_time * (tau - tau_n) ** 2
    )


@pytest.mark.parametrize("psi", [0.0, 0.4])
def test_unpushed_the_plans_step_is_kept(psi):
    x = _walk(psi=psi)
    out = _out(STEP, x)
    np.testing.assert_allclose(out["u"], x["u_nom"], atol=1e-9)
    assert out["t_left"][0] == pytest.approx(x["t_nom"], abs=1e-9)
    np.testing.assert_allclose(out["offset"], x["b_nom"], atol=1e-9)


def _brute(x: dict) -> tuple[float, float]:
    """The least cost over a dense grid of tau, the landing point clipped per axis (the walking frame
    is the world's at psi = 0): an independent search, not the bisection."""
    lo_t = max(P.t_min - x["elapsed"], P.t_react)
    hi_t = max(P.t_max - x["elapsed"], lo_t)
    taus = np.exp(OMEGA * np.linspace(lo_t, hi_t, 200001))
    side = x["side"]
    lo = np.array([-P.length_max, P.width_min if side > 0 else -P.width_max])
    hi = np.array([P.length_max, P.width_max if side > 0 else -P.width_min])
    d, r = x["dcm"] - x["stance"], x["stance"]
    n = x["u_nom"] - r  # per tau: the unconstrained landing point, clipped, then the cost
    v = (P.w_step * n[None, :] + P.w_offset * (d[None, :] * taus[:, None] - x["b_nom"][None, :])) / (
        P.w_step + P.w_offset
    )
    v = np.clip(v, lo, hi)
    u = r + v
    b = r + d[None, :] * taus[:, None] - u
    tau_n = min(max(math.exp(OMEGA * x["t_nom"]), taus[0]), taus[-1])
    cost = (
        P.w_step * np.sum((u - x["u_nom"]) ** 2, axis=1)
        + P.w_offset * np.sum((b - x["b_nom"]) ** 2, axis=1)
        + P.w_time * (taus - tau_n) ** 2
    )
    k = int(np.argmin(cost))
    return float(cost[k]), float(taus[k])


@pytest.mark.parametrize("seed", range(12))
def test_the_solution_is_the_problems_minimum(seed):
    rng = np.random.default_rng(seed)
    x = _walk(dcm_push=rng.normal(scale=0.12, size=2), elapsed=float(rng.uniform(0.0, 0.95 - P.t_react)))
    out = _out(FREE, x)
    brute_cost, brute_tau = _brute(x)
    ours = _cost(x, out["u"], float(out["tau"][0]))
    assert ours <= brute_cost * (1 + 1e-6) + 1e-12  # no worse than the best of 200,001 candidates
    assert out["tau"][0] == pytest.approx(brute_tau, rel=1e-3)


@pytest.mark.parametrize("seed", range(12))
def test_the_limits_hold(seed):
    rng = np.random.default_rng(100 + seed)
    psi = float(rng.normal(scale=0.5))
    x = _walk(dcm_push=rng.normal(scale=0.25, size=2), elapsed=float(rng.uniform(0.0, 1.1)), psi=psi)
    out = _out(BARE, x)
    c, s = math.cos(psi), math.sin(psi)
    rel = np.array([[c, s], [-s, c]]) @ (out["u"] - x["stance"])  # in the walking frame
    assert -P.length_max - 1e-12 <= rel[0] <= P.length_max + 1e-12
    assert -P.width_max - 1e-12 <= rel[1] <= -P.width_min + 1e-12  # the right foot stays right: no crossing
    t = float(out["t_left"][0])
    assert (
        max(P.t_min - x["elapsed"], 0.0) - 1e-9 <= t <= max(P.t_max - x["elapsed"], P.t_min - x["elapsed"], 0.0) + 1e-9
    )
    assert out["tau"][0] == pytest.approx(math.exp(OMEGA * t), rel=1e-12)
    b = x["stance"] + (x["dcm"] - x["stance"]) * out["tau"][0] - out["u"]
    np.testing.assert_allclose(out["offset"], b, atol=1e-12)


def test_the_swing_foot_is_given_the_time_to_get_there():
    for elapsed, push in ((0.3, 0.1), (0.5, 0.05), (0.7, 0.3), (0.8, 0.2)):
        x = _walk(dcm_push=(push, 0.0), elapsed=elapsed)
        x["swing"] = x["stance"] + np.array([-0.3, -0.2])  # the swing foot still at its lift-off place
        out, free = _out(BARE, x), _out(FREE, x)
        assert free["t_left"][0] < np.linalg.norm(free["u"] - x["swing"]) / P.v_swing  # out of reach
        assert np.linalg.norm(out["u"] - x["swing"]) / P.v_swing <= out["t_left"][0] + 1e-9


def test_what_the_ankles_can_mend_is_left_to_them():
    """A deviation of the DCM within the CoP's reach times (1 - e^{-omega T}) keeps the plan's step; one
    beyond it moves the step by what lies beyond only."""
    x = _walk(elapsed=0.3)
    room = 1 - math.exp(-OMEGA * x["t_nom"])
    inside = _out(STEP, _walk(dcm_push=(0.95 * P.ankle_x * room, -0.95 * P.ankle_y * room), elapsed=0.3))
    np.testing.assert_allclose(inside["u"], x["u_nom"], atol=1e-9)
    assert inside["t_left"][0] == pytest.approx(x["t_nom"], abs=1e-9)
    beyond = (P.ankle_x * room + 0.03, 0.0)
    ours = _out(STEP, _walk(dcm_push=beyond, elapsed=0.3))
    bare = _out(BARE, _walk(dcm_push=(0.03, 0.0), elapsed=0.3))
    np.testing.assert_allclose(ours["u"], bare["u"], atol=1e-9)
    assert ours["t_left"][0] == pytest.approx(bare["t_left"][0], abs=1e-9)


def test_a_push_is_answered_by_the_step_a_person_takes():
    base = _out(STEP, _walk())
    forward = _out(STEP, _walk(dcm_push=(0.06, 0.0)))
    assert forward["u"][0] > base["u"][0] + 0.05 or forward["t_left"][0] < base["t_left"][0] - 0.05
    outward = _out(STEP, _walk(dcm_push=(0.0, -0.05)))  # towards the swing foot's side (right)
    assert outward["u"][1] < base["u"][1] - 0.05  # a wider step
    inward = _out(STEP, _walk(dcm_push=(0.0, 0.15)))  # towards the stance foot: the swing foot may not cross
    assert inward["u"][1] <= 0.1 - P.width_min + 1e-12
    for push, out in (((0.06, 0.0), forward), ((0.0, -0.05), outward)):
        x = _walk(dcm_push=push)
        # the adjusted step lands nearer the nominal offset than the plan's own step would
        plan_b = x["stance"] + (x["dcm"] - x["stance"]) * math.exp(OMEGA * x["t_nom"]) - x["u_nom"]
        assert np.linalg.norm(out["offset"] - x["b_nom"]) < 0.5 * np.linalg.norm(plan_b - x["b_nom"])


def test_the_push_maps_count_every_push_up_to_the_first_fall():
    from sim.biped.sweep_maps import held, table

    def rows(stepping, survived):
        return [
            {"phase": "single", "stepping": stepping, "direction_deg": 0.0, "impulse_ns": i, "survived": ok}
            for i, ok in zip((5.0, 10.0, 15.0, 20.0), survived, strict=True)
        ]

    data = rows("fixed", (True, False, True, False)) + rows("adjusted", (True, True, True, False))
    assert held(data, 0.0, "single", "fixed") == (5.0, 15.0)  # a survival after a fall is not "up to"
    assert held(data, 0.0, "single", "adjusted") == (15.0, 15.0)
    assert held(rows("fixed", (False,) * 4), 0.0, "single", "fixed") == (0.0, 0.0)
    assert held(data, 90.0, "single", "fixed") == (0.0, 0.0)  # no rows there
    lines = table(data, 62.0)
    assert "| single | 0 | 5 (15) | 0.081 | 15 (15) | 0.242 | 1.00 |" in lines


def test_the_push_sweep_refuses_an_unknown_stepping():
    from sim.biped.sweep import row

    with pytest.raises(BadValueError, match="stepping must be one of fixed, adjusted"):
        row("walk-push", {"push_n": 10.0, "stepping": "hopping"}, 0)
    with pytest.raises(BadValueError, match="stepping must be one of fixed, adjusted, eager"):
        row("stand-push", {"push_n": 10.0, "stepping": "hopping"}, 0)


def test_the_report_carries_the_push_sweeps_table(tmp_path):
    import json

    from sim.biped.report import section

    run = tmp_path / "biped-walk"
    run.mkdir()
    metrics = {
        "control": "torque",
        "fell": False,
        "steps_completed": 5,
        "steps_planned": 5,
        "rms_dcm_err_m": 1e-3,
        "max_dcm_err_m": 9e-3,
        "cop_outside_support_s": 0.0,
        "cop_rate_rms_m_s": 0.1,
        "peak_foot_force_n": 600.0,
        "qp_fail_ticks": 0,
        "qp_iterations_median": 1,
        "qp_iterations_max": 3,
        "qp_time_us_median": 20.0,
        "qp_time_us_p99": 40.0,
    }
    (run / "metrics.json").write_text(json.dumps(metrics))
    assert not any("Pushes survived" in line for line in section(tmp_path))
    sweep = tmp_path / "sweeps" / "biped-push"
    sweep.mkdir(parents=True)
    (sweep / "push.md").write_text("| phase | direction [deg] |\n| single | 0 |\n")
    lines = section(tmp_path)
    at = next(i for i, line in enumerate(lines) if "Pushes survived" in line)
    assert lines[at + 2 : at + 4] == ["| phase | direction [deg] |", "| single | 0 |"]


def test_a_standing_plan_holds_the_rest_state_and_the_stand_sweep_tables_it():
    from sim.biped.sweep_maps import stand_table

    plan = Plan.standing(Gait(), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0), 4.0)
    for t in (0.0, 1.0, 3.9):
        r = plan.at(t)
        np.testing.assert_allclose(r.com, [0.0, 0.0, Gait().z_com])
        np.testing.assert_allclose(r.dcm, r.com)
        np.testing.assert_allclose(r.com_vel, 0.0)
        assert r.contact == (True, True) and r.phase == "ds" and r.support_share == 0.5
    assert plan.step_at(1.0) is None and plan.duration == 4.0 and not plan.footholds
    with pytest.raises(BadValueError, match="duration > 0"):
        Plan.standing(Gait(), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0), 0.0)
    rows = [
        {"direction_deg": 0.0, "impulse_ns": i, "survived": ok, "stepping": "fixed", "steps_planned": 0}
        for i, ok in ((5.0, True), (10.0, True), (15.0, False), (20.0, True))
    ] + [
        {"direction_deg": 0.0, "impulse_ns": i, "survived": True, "stepping": "adjusted", "steps_planned": n}
        for i, n in ((5.0, 0), (10.0, 0), (15.0, 2), (20.0, 2))
    ]
    line = next(x for x in stand_table(rows, 62.0) if x.startswith("| 0 |"))
    assert line == "| 0 | 10 (20) | 0.161 | x | 20 (20) | 0.323 | 2 |"


def test_a_nan_dcm_gives_a_nan_step_not_a_bounded_one():
    x = _walk()
    x["dcm"] = np.array([np.nan, 0.0])
    out = _out(STEP, x)
    assert np.isnan(out["u"]).all() and np.isnan(out["t_left"]).all()


def test_the_loop_keeps_its_plan_on_a_nan_dcm_and_when_nothing_pushes():
    from sim.biped.dcm import Gait, Plan
    from sim.biped.run import adjust_step
    from tests.conftest import library

    fn = library("biped").functions["step_adjust"]
    plan = Plan(Gait(z_com=load_params().z_com))  # the adjuster's pendulum
    t = 1.4  # in the first single support
    ref = plan.at(t)
    assert adjust_step(plan, fn, ref, t, np.array([np.nan, np.nan])) is plan
    assert adjust_step(plan, fn, ref, t, ref.dcm[0:2]) is plan  # on its plan: the plan's step
    pushed = adjust_step(plan, fn, ref, t, ref.dcm[0:2] + np.array([0.05, 0.0]))
    assert pushed is not plan and pushed.footholds[0][1][0] > plan.footholds[0][1][0]


def test_a_standing_robot_steps_only_when_its_dcm_nears_the_edge_and_with_the_right_foot() -> None:
    """``recovery_step``: no step while the DCM is within ``recover_dcm`` of the plan's or well inside
    the support polygon (the ankles can bring it back); beyond, a sideways push is answered by the
    foot on that side, a forward or backward one by the foot the DCM moves away from, and ``eager``
    (a margin wider than the polygon) steps at any deviation beyond ``recover_dcm``."""
    gait = Gait()
    stand = Plan.standing(gait, (0.0, 0.1, 0.0), (0.0, -0.1, 0.0), 4.0)
    t = 1.6
    ref = stand.at(t)
    rest = ref.dcm[0:2]
    assert recovery_step(stand, ref, t, rest) is stand
    assert recovery_step(stand, ref, t, rest + np.array([0.06, 0.0])) is stand  # far enough, but well inside
    assert recovery_step(stand, ref, t, rest + np.array([np.nan, 0.0])) is stand
    ahead = recovery_step(stand, ref, t, rest + np.array([0.1, 0.02]))  # past the soles' front edge, a little left
    assert [f for f, _ in ahead.footholds] == ["r", "l"]
    assert ahead.footholds[0][1][0] > 0.1
    side = recovery_step(stand, ref, t, rest + np.array([0.02, 0.16]))
    assert [f for f, _ in side.footholds] == ["l", "r"]
    assert ahead.lift_off[0] == pytest.approx(t + gait.recover_shift)
    assert recovery_step(ahead, ahead.at(t + 0.01), t + 0.01, rest + np.array([0.2, 0.0])) is ahead  # one recovery
    eager = Plan.standing(replace(gait, recover_margin=1.0), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0), 4.0)
    assert recovery_step(eager, ref, t, rest + np.array([0.06, 0.0])).footholds


def test_the_push_table_puts_the_anchors_per_kg_beside_ours():
    from sim.biped.sweep_maps import ANCHORS, anchors_table

    data = [
        {"phase": p, "stepping": "adjusted", "direction_deg": d, "impulse_ns": 10.0, "survived": True}
        for p in ("single", "double")
        for d in (0.0, 90.0)
    ] + [{"phase": "single", "stepping": "adjusted", "direction_deg": 90.0, "impulse_ns": 5.0, "survived": True}]
    data[-2]["survived"] = False  # double 90: the 10 N s push fell, so 0 there
    lines = anchors_table(data, 50.0)
    for a in ANCHORS:
        assert any(a.robot in line and f"| {a.impulse_ns / a.mass_kg:.2f} |" in line for line in lines)
    assert lines[-1].startswith("| this sweep | biped | 50.0 |") and "| 0-10 | 0.00-0.20 |" in lines[-1]


def test_the_stand_sweep_draws_its_map_and_writes_its_table(tmp_path):
    from sim.biped.sweep_maps import maps

    rows = [
        {"direction_deg": d, "impulse_ns": i, "survived": i < 20.0 or s != "fixed", "stepping": s, "steps_planned": 0}
        for d in (0.0, 90.0, 180.0, 270.0)
        for i in (10.0, 15.0, 20.0)
        for s in ("fixed", "adjusted", "eager")
    ]
    written = maps("stand-push", rows, tmp_path)
    assert [p.name for p in written] == ["stand.png", "stand.md"]
    assert (tmp_path / "stand.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| 0 | 15 (15) | 0.242 | 0 | 20 (20) |" in (tmp_path / "stand.md").read_text()


def test_a_push_towards_the_stance_foot_in_double_support_lifts_a_step_sooner() -> None:
    """``lift_sooner``: no change within ``early_dcm`` of the plan's DCM, for a DCM still on the swing
    foot's side of the stance foot or over it, on NaN, or in a single support; a DCM pushed near the
    stance sole's outer edge (``early_margin``) or beyond it, sideways, lifts the foot that landed
    last again ``early_lead`` from now (``restepped``, ``2 dev`` out); pushed back as well (beyond
    ``restep_ratio``), with re-steps turned off, or in a double support cut short, it lifts the swing
    foot then instead; so does a DCM pushed forward beyond the stance sole's toe (``early_toe`` inside
    it), not one inside it."""
    gait = Gait()
    plan = Plan(gait)
    t = plan.touch_down[0] + 0.05  # the left foot lifts next; the right foot (y -0.1) will stand
    ref = plan.at(t)
    here = ref.dcm[0:2]
    assert lift_sooner(plan, ref, t, here) is plan
    assert lift_sooner(plan, ref, t, here + np.array([0.0, 0.02])) is plan  # within early_dcm
    assert lift_sooner(plan, ref, t, here + np.array([0.0, 0.1])) is plan  # pushed towards the swing foot
    assert lift_sooner(plan, ref, t, np.array([here[0], np.nan])) is plan
    assert lift_sooner(plan, plan.at(1.5), 1.5, here - np.array([0.0, 0.2])) is plan  # single support
    pushed = here.copy()
    pushed[1] = plan.stance[1][1]  # over the right foot: its ankle still holds it
    assert lift_sooner(plan, ref, t, pushed) is plan
    pushed[1] = plan.stance[1][1] - 0.05  # near its outer edge, sideways: the right foot steps again
    again = lift_sooner(plan, ref, t, pushed)
    assert [f for f, _ in again.footholds[:3]] == ["r", "r", "l"] and len(again.footholds) == gait.steps + 1
    assert again.lift_off[1] == pytest.approx(t + gait.early_lead)
    assert again.touch_down[1] == pytest.approx(t + gait.early_lead + gait.recover_ss)
    dev = pushed - here
    np.testing.assert_allclose(again.footholds[1][1][0:2], plan.footholds[0][1][0:2] + 2.0 * dev)
    back = pushed - np.array([1.01 * abs(dev[1]) / gait.restep_ratio, 0.0])  # not mostly sideways
    never = Plan(replace(gait, restep_ratio=math.inf))
    short = plan.lifted(t, plan.touch_down[0] + 0.5 * gait.t_ds - 0.01)  # a double support cut short
    for sooner in (
        lift_sooner(plan, ref, t, back),
        lift_sooner(never, never.at(t), t, pushed),
        lift_sooner(short, short.at(t), t, pushed),
    ):
        assert [f for f, _ in sooner.footholds] == [f for f, _ in plan.footholds]
        assert sooner.lift_off[1] == pytest.approx(t + gait.early_lead)
    at_edge = lift_sooner(again, again.at(t + 0.01), t + 0.01, pushed)
    assert at_edge is again  # already lifting within early_lead
    toe = plan.stance[1][0] + 0.5 * FOOT_LENGTH  # forward, beyond the right sole's toe: the left foot lifts
    inside, ahead = np.array([toe - 0.01, here[1]]), np.array([toe + 0.01, here[1]])
    assert lift_sooner(plan, ref, t, inside) is plan
    never = Plan(replace(gait, early_toe=-math.inf))
    assert lift_sooner(never, never.at(t), t, ahead + np.array([1.0, 0.0])) is never
    for lifted in (lift_sooner(plan, ref, t, ahead), lift_sooner(Plan(replace(gait, early_toe=0.02)), ref, t, inside)):
        assert [f for f, _ in lifted.footholds] == [f for f, _ in plan.footholds]
        assert lifted.lift_off[1] == pytest.approx(t + gait.early_lead)


def test_a_swing_foot_that_meets_the_ground_early_lands_there_and_then() -> None:
    """``touch_down_sooner``: no change outside the single support's last ``contact_window`` (and its
    last two ticks), for a swing sole carrying at most ``contact_fz``, for the stance sole's force,
    for a DCM within ``early_dcm`` of the plan's, or on NaN; pushed, a loaded swing sole in the window
    lands the step now, on its foothold, the later footholds and times staying."""
    gait = Gait()
    plan = Plan(gait)
    td = plan.touch_down[0]  # the right foot swings first
    loaded = np.array([500.0, 1.5 * gait.contact_fz])
    t = td - 0.5 * gait.contact_window
    ref = plan.at(t)
    pushed = ref.dcm[0:2] + np.array([0.0, -1.5 * gait.early_dcm])

    def sooner(t: float, fz: np.ndarray, dcm: np.ndarray = pushed) -> Plan:
        return touch_down_sooner(plan, plan.at(t), t, dcm, fz)

    assert sooner(td - 2.0 * gait.contact_window, loaded) is plan  # too early
    assert sooner(td - 1.5 * DT, loaded) is plan  # landing anyway
    assert sooner(td + 0.05, loaded) is plan  # double support
    assert sooner(t, np.array([500.0, gait.contact_fz])) is plan
    assert sooner(t, np.array([500.0, np.nan])) is plan
    assert sooner(t, np.array([loaded[1], 0.0])) is plan  # the stance sole
    assert sooner(t, loaded, ref.dcm[0:2] + np.array([0.0, -0.5 * gait.early_dcm])) is plan  # on the plan
    assert sooner(t, loaded, np.array([np.nan, 0.0])) is plan
    landed = sooner(t, loaded)
    assert landed.touch_down[0] == pytest.approx(t + DT, abs=1e-12)
    assert landed.lift_off == plan.lift_off and landed.touch_down[1:] == plan.touch_down[1:]
    assert landed.footholds == plan.footholds
    assert landed.at(t + 2 * DT).contact == (True, True) and plan.at(t + 2 * DT).contact == (True, False)
