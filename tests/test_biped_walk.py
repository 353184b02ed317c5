"""The biped walks in PyBullet under the generated controller, and each logged QP solve is right.

One short walk (two steps, 3.6 s simulated) through ``biped_wbc_step`` (generated QP data, the
embedded solver, torques; the IK QP and the servo law). On logged ticks the QP data are rebuilt by
CasADi and solved again by DAQP: the C solution must satisfy the constraints (base dynamics, cone,
torque limits; joint limits for the IK) and equal DAQP's within the solver tolerances, and the
torques and the planned configurations must follow from the solutions.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from codegen.registry import load_model
from models.biped import HERE, load_params
from models.biped.wbc import WBC
from models.common.urdf import parse
from sim.biped.control import WBCController
from sim.biped.dcm import Gait
from sim.biped.run import Scenario, run
from sim.biped.sweep import PUSH_S, REST_SPEED, STAND_PUSH_T, STAND_S, push_start
from tests.conftest import ROOT

daqp = pytest.importorskip("daqp")

T_MAX = 3.6  # initial double support (1 s) and two steps of 1.2 s, plus the landing


@pytest.fixture(scope="module")
def walk():
    ctl = WBCController()
    metrics, log = run(Scenario("walk"), ctl, t_max=T_MAX)
    return metrics, log


def test_the_step_adjuster_leaves_the_unpushed_walk_as_planned(walk):
    """The same two steps with the adjuster off (the walk fixture runs with it on): the same motion,
    tick for tick, since what the ankles mend is left to them."""
    _, with_adjuster = walk
    _, fixed = run(Scenario("walk", adjust=False), WBCController(), t_max=T_MAX)
    np.testing.assert_array_equal(np.asarray(with_adjuster.q), np.asarray(fixed.q))


def test_walks_two_steps_without_falling(walk):
    metrics, _ = walk
    out = ROOT / "out" / "checks"
    out.mkdir(parents=True, exist_ok=True)
    (out / "biped_walk_short.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    assert not metrics["fell"]
    assert metrics["steps_completed"] >= 2
    assert metrics["qp_fail_ticks"] == 0
    assert metrics["max_dcm_err_m"] < 0.05


def test_logged_qp_solutions_are_feasible_and_equal_daqp(walk):
    _, log = walk
    wbc = load_model("biped").function("wbc_qp")
    rows = WBC(parse(HERE / "model.urdf"), load_params()).rows
    ticks = np.linspace(10, len(log.t) - 1, 40).astype(int)
    worst = {"x": 0.0, "dyn": 0.0, "cone": 0.0, "tau_lim": 0.0, "tau": 0.0}
    for k in ticks:
        d = {n: v.full() for n, v in wbc(**log.inputs[k]).items()}
        H, g, A, lo, hi = d["H"], d["g"].ravel(), d["A"], d["lo"].ravel(), d["hi"].ravel()
        x = log.x[k]
        sense = np.where(lo == hi, 5, 0).astype(np.int32)
        ref, _, flag, _ = daqp.solve(H, g, A, np.minimum(hi, 1e30), np.maximum(lo, -1e30), sense)
        assert flag == 1, f"DAQP failed on tick {k}"
        ax = A @ x
        worst["x"] = max(worst["x"], np.max(np.abs(x - ref)) / max(1.0, np.max(np.abs(ref))))
        assert len(hi) == rows["wrench"].stop
        dyn, faces, tq = rows["dynamics"], rows["faces"], rows["torque"]
        worst["dyn"] = max(worst["dyn"], np.max(np.abs(ax[dyn] - lo[dyn])))
        worst["cone"] = max(worst["cone"], max(0.0, np.max(ax[faces] - hi[faces])) / max(1.0, np.max(np.abs(ax))))
        worst["tau_lim"] = max(worst["tau_lim"], max(0.0, np.max(ax[tq] - hi[tq]), np.max(lo[tq] - ax[tq])))
        tau = d["T"] @ x + d["t0"].ravel()
        worst["tau"] = max(worst["tau"], np.max(np.abs(tau - log.tau[k])))
    (ROOT / "out" / "checks" / "biped_qp_vs_daqp.json").write_text(json.dumps(worst, indent=2) + "\n")
    assert worst["x"] < 1e-6
    assert worst["dyn"] < 1e-8
    assert worst["cone"] < 1e-9
    assert worst["tau_lim"] < 1e-8
    assert worst["tau"] < 1e-9


def test_logged_ik_solutions_respect_limits_and_equal_daqp(walk):
    _, log = walk
    model = load_model("biped")
    ik, integrate = model.function("ik_qp"), model.function("integrate")
    worst = {"v": 0.0, "limits": 0.0, "integrate": 0.0}
    ticks = np.linspace(10, len(log.t) - 2, 30).astype(int)
    for k in ticks:
        q_d, v_d = log.ik[k]
        d = {n: x.full() for n, x in ik(q_d=q_d, ref=log.inputs[k]["ref"]).items()}
        ref, _, flag, _ = daqp.solve(d["H"], d["g"].ravel(), d["A"], d["hi"].ravel(), d["lo"].ravel())
        assert flag == 1
        worst["v"] = max(worst["v"], np.max(np.abs(v_d - ref)) / max(1.0, np.max(np.abs(ref))))
        ax = d["A"] @ v_d
        worst["limits"] = max(worst["limits"], np.max(ax - d["hi"].ravel()), np.max(d["lo"].ravel() - ax), 0.0)
        nxt = integrate(q=q_d, v=v_d)["q_next"].full().ravel()
        worst["integrate"] = max(worst["integrate"], np.max(np.abs(nxt - log.ik[k + 1][0])))
    (ROOT / "out" / "checks" / "biped_ik_vs_daqp.json").write_text(json.dumps(worst, indent=2) + "\n")
    assert worst["v"] < 1e-6
    assert worst["limits"] < 1e-9
    assert worst["integrate"] < 1e-12


def test_failed_solve_gives_the_damped_fallback():
    """Non-finite data: status 5, the previous torques decayed and damped, within the limits."""
    ctl = WBCController()
    q = np.zeros(19)
    q[6] = 1.0
    q[2] = np.nan
    ctl.tau = np.full(12, 10.0)
    v = np.zeros(18)
    v[6:] = 1.0
    tick = ctl.step(q, v, np.zeros(34))
    assert tick.status == ctl.FALLBACK and tick.qp_status != 0
    np.testing.assert_allclose(tick.tau, 0.9 * 10.0 - 2.0 * 1.0)
    assert np.all(tick.x == 0)


def test_standing_a_push_past_the_ankles_is_answered_by_two_steps_and_the_robot_comes_to_rest():
    """Standing, a 20 N s forward push: without a step the robot falls; with the recovery step it
    steps and closes, its feet land where planned, and it ends at rest (the CoM's speed)."""
    controller = WBCController()
    push = Scenario("stand", push_n=200.0, push_t=STAND_PUSH_T, push_s=PUSH_S, stand=STAND_S)
    fixed, _ = run(replace(push, adjust=False), controller)
    stepped, log = run(push, controller)
    assert fixed["fell"] and fixed["steps_planned"] == 0
    assert not stepped["fell"] and stepped["steps_planned"] == 2 and stepped["steps_completed"] == 2
    assert stepped["end_speed_m_s"] < REST_SPEED  # the pelvis at rest over the last 0.2 s
    pelvis = np.asarray(log.q)[:, 0:2]
    assert np.linalg.norm(pelvis[-1] - pelvis[0]) > 0.1  # it moved to get there: steps, not the ankles


def _double_support_push(push_n: float, direction_deg: float, steps: int = 5, **without: float) -> None:
    """A walk pushed (``push_n`` N for ``PUSH_S``) in the double support before the left foot lifts:
    with the gait's ``without`` settings (a rule turned off) the robot falls, with the default gait it
    walks all its ``steps`` steps (the plan's five, and a re-step)."""
    controller = WBCController()
    gait = Gait()
    push = Scenario(
        "walk", push_n=push_n, push_t=push_start(gait, "double"), push_s=PUSH_S, push_dir_deg=direction_deg, gait=gait
    )
    off, _ = run(replace(push, gait=replace(gait, **without)), controller)
    on, _ = run(push, controller)
    assert off["fell"]
    assert not on["fell"] and on["steps_completed"] == on["steps_planned"] == steps


def test_walking_a_push_towards_the_stance_side_in_double_support_is_met_by_lifting_sooner():
    """Walking, a 21 N s push back and to the right in the double support before the left foot
    lifts: waiting for the plan's lift-off, the robot falls; lifting the left foot as the DCM nears
    the right sole's outer edge (``lift_sooner``), it walks all five steps."""
    _double_support_push(210.0, 225.0, early_dcm=10.0)  # never lifts sooner


def test_walking_a_push_back_and_right_in_double_support_is_met_by_landing_when_the_foot_meets_the_ground():
    """Walking, a 20 N s push back and to the right in the double support before the left foot lifts:
    the left foot, sent beside the right one, meets the ground before its planned touch-down. Held off
    the ground by the plan until then, the robot falls; landed on the measured contact
    (``touch_down_sooner``), it walks all five steps."""
    _double_support_push(200.0, 225.0, contact_fz=1e9)  # never lands sooner


def test_walking_a_forward_push_in_double_support_is_met_by_lifting_once_the_dcm_passes_the_toe():
    """Walking, a 30 N s push forward in the double support before the left foot lifts: waiting for
    the plan's lift-off, the robot falls; lifting the left foot once the DCM passes the right sole's
    toe (``lift_sooner``, ``early_toe``), it walks all five steps."""
    _double_support_push(300.0, 0.0, early_toe=-math.inf)  # never for a push forward


def test_walking_a_sideways_push_in_double_support_is_met_by_the_landed_foot_stepping_again():
    """Walking, an 18.6 N s push to the right (0.3 N s/kg) in the double support before the left foot
    lifts: with the left foot sent beside the right one first, the robot falls; with the right foot,
    just landed, stepping out again at once and the left closing beside it (``lift_sooner``'s
    re-step), it walks all six steps."""
    _double_support_push(186.0, 270.0, steps=6, restep_ratio=math.inf)  # never re-steps
