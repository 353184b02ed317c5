"""The terms the controller adds to the paper's law, each checked on its own through the CasADi function."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from models.sixtrack import kinematics as kin
from models.sixtrack.params import load_params
from sim.sixtrack.pose import drive_theta
from sim.sixtrack.robot import Actuation
from sim.sixtrack.run import PHYSICS_HZ, RATE_HZ

P = load_params()


@pytest.fixture(scope="module")
def ctrl(sixtrack):
    return sixtrack.controllers[0].function


_T = ca.SX.sym("t", 12)
FK = ca.Function("fk", [_T], [kin.end_points(P, _T)])


def _inputs(theta: np.ndarray | None = None, pd_dot: np.ndarray | None = None, **over):
    """On-plan inputs for ``theta`` (the drive pose by default): the plan is where the end points are.
    ``pd_dot`` is the feed-forward, given as the plan's motion per metre at a pace of 1 m/s."""
    theta = drive_theta(P) if theta is None else theta
    pos = np.array([0.0, 0.0, 0.36])
    actual = (pos + np.array(FK(theta)).reshape(6, 3)).ravel()
    x = {
        "pos": pos,
        "rpy": np.zeros(3),
        "vel": np.array([0.4, 0.0, 0.0]),
        "omega_z": 0.0,
        "theta": theta,
        "dtheta_p": np.zeros(6),
        "belt": np.array([0.4, 0.4]),
        "pd": actual,
        "pd_s": np.tile([1.0, 0.0, 0.0], 6),
        "com_d": pos,
        "sd_max": 0.4,
        "sd_cap": 1e3,
        "dt": 0.02,
        "slip_gain": 1.0,
        "rho_f": np.zeros(2),
        "dtheta_f": np.zeros(6),
        "s": 3.0,
        "sd": 0.4,
    }
    if pd_dot is not None:
        x.update(pd_s=pd_dot, sd_max=1.0, sd=1.0)
    x.update(over)
    return x


def _pace(ctrl, **over) -> tuple[float, float]:
    out = ctrl(**_inputs(**over))
    return float(out["sd_next"]), float(out["s_next"])


def test_pace_follows_the_plan_and_the_cap_and_rises_gently(ctrl):
    assert _pace(ctrl) == pytest.approx((0.4, 3.0 + 0.4 * 0.02), rel=1e-12)
    assert _pace(ctrl, sd_cap=0.3)[0] == pytest.approx(0.3, rel=1e-12)
    assert _pace(ctrl, sd=0.1)[0] == pytest.approx(0.1 + P.pace_accel * 0.02, rel=1e-12)
    assert _pace(ctrl, sd=0.1, sd_max=0.0)[0] == 0.0  # it may stop at once


def test_pace_slows_as_the_flippers_lag_or_the_machine_trails(ctrl):
    """The machine's shape against the plan's (the end points' errors less their mean) and how far the
    CoM trails along its heading slow it; a sideways offset of the whole machine does not."""
    base = _inputs()
    one_leg = base["pd"].copy()
    one_leg[2] += P.pace_err_free + P.pace_err_half  # one end point off by that, relative to the rest
    mean = one_leg.reshape(6, 3).mean(axis=0) - base["pd"].reshape(6, 3).mean(axis=0)
    off = float(np.linalg.norm(np.array([0.0, 0.0, P.pace_err_free + P.pace_err_half]) - mean))
    excess = (off - P.pace_err_free) / P.pace_err_half
    assert _pace(ctrl, pd=one_leg)[0] == pytest.approx(0.4 / (1 + excess**P.pace_shape), rel=1e-9)
    sideways = base["pd"] + np.tile([0.0, 0.5, 0.2], 6)  # the whole machine off the plan: no shape error
    assert _pace(ctrl, pd=sideways, com_d=base["com_d"] + np.array([0.0, 0.5, 0.2]))[0] == pytest.approx(0.4)
    trailing = base["com_d"] + np.array([P.pace_com_half, 0.0, 0.0])  # the plan's CoM ahead by com_half
    assert _pace(ctrl, com_d=trailing)[0] == pytest.approx(0.2, rel=1e-9)
    leading = base["com_d"] - np.array([P.pace_com_half, 0.0, 0.0])
    assert _pace(ctrl, com_d=leading)[0] == pytest.approx(0.4, rel=1e-12)
    far = base["com_d"] + np.array([100.0, 0.0, 0.0])
    assert _pace(ctrl, com_d=far)[0] == pytest.approx(0.4 * P.pace_min_share, rel=1e-9)  # the floor
    worse = [_pace(ctrl, com_d=base["com_d"] + np.array([e, 0.0, 0.0]))[0] for e in (0.05, 0.1, 0.2, 0.4)]
    assert worse == sorted(worse, reverse=True) and len(set(worse)) == len(worse)


def test_pace_ignores_a_turn_of_the_whole_machine(ctrl):
    """A heading error (the plan's end points turned as a whole about the CoM) is no shape error: it
    does not slow the pace, while the same turn of one end point alone does."""
    base = _inputs()
    ends = base["pd"].reshape(6, 3)
    c, s = np.cos(0.4), np.sin(0.4)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    turned = base["pos"] + (ends - base["pos"]) @ turn.T
    assert _pace(ctrl, pd=turned.ravel())[0] == pytest.approx(0.4, rel=1e-9)
    one = ends.copy()
    one[0] = turned[0]
    assert _pace(ctrl, pd=one.ravel())[0] < 0.4 * 0.9


def test_clip_offset_keeps_the_shape_and_clips_the_offset():
    err = ca.SX.sym("e", 18)
    clip = ca.Function("clip", [err], [kin.clip_offset(P, err)])
    shape = np.random.default_rng(3).normal(0.0, 0.05, (6, 3))
    shape -= shape.mean(axis=0)
    for offset in ([0.0, 0.1, 0.05], [0.0, 2.0, 0.0], [3.0, -4.0, 1.0]):
        e = shape + np.array(offset)
        out = np.array(clip(e.ravel())).reshape(6, 3)
        np.testing.assert_allclose(out - out.mean(axis=0), shape, atol=1e-12)  # the shape is kept
        norm = np.linalg.norm(offset)
        want = np.array(offset) * min(1.0, P.offset_max / norm)
        np.testing.assert_allclose(out.mean(axis=0), want, atol=1e-12)


def test_lateral_steer_keeps_the_approach_angle_bounded():
    """Near the plan the steering's yaw rate is ``K_lat v e_lat``; far off it saturates at
    ``K approach_max``, the rate the heading feedback balances at that approach angle."""
    rpy, vel, err, rel = ca.SX.sym("rpy", 3), ca.SX.sym("v", 3), ca.SX.sym("e", 18), ca.SX.sym("r", 18)
    steer = ca.Function("steer", [rpy, vel, err, rel], [kin.lateral_steer(P, rpy, vel, err, rel)])
    arm = np.tile([1.0, 0.0, 0.0], 6)  # every point 1 m ahead of the CoM: its y velocity is the yaw rate

    def rate(e_lat: float, v: float) -> float:
        out = np.array(steer(np.zeros(3), [v, 0.0, 0.0], np.tile([0.0, e_lat, 0.0], 6), arm)).reshape(6, 3)
        return float(out[0, 1])

    assert rate(0.01, 0.4) == pytest.approx(P.K_lat * 0.4 * 0.01, rel=1e-3)
    assert rate(-0.01, 0.4) == pytest.approx(-P.K_lat * 0.4 * 0.01, rel=1e-3)
    far = [rate(e, 0.8) for e in (0.5, 2.0, 20.0)]
    assert far == sorted(far) and far[-1] == pytest.approx(P.K * P.approach_max, rel=1e-6)
    assert far[-1] < P.K_lat * 0.8 * 2.0  # the unbounded law would ask more already at 2 m


def test_clip_belt_turn_bounds_the_turn_and_keeps_the_rest():
    u = ca.SX.sym("u", 8)
    clip = ca.Function("clip", [u], [kin.clip_belt_turn(P, u)])
    bound = P.turn_fb_max * P.B / 2
    flippers = np.linspace(-0.3, 0.3, 6)
    for half in (0.01, -0.1, 0.5, 5.0):
        out = np.array(clip(np.concatenate([[0.2 + half, 0.2 - half], flippers]))).ravel()
        assert (out[0] + out[1]) / 2 == pytest.approx(0.2, abs=1e-15)  # the mean speed is kept
        assert (out[0] - out[1]) / 2 == pytest.approx(bound * np.tanh(half / bound), rel=1e-12)
        np.testing.assert_array_equal(out[2:], flippers)
    assert abs(float(clip(np.r_[0.01, -0.01, flippers])[0]) - 0.01) < 1e-3 * 0.01  # a small turn is left alone


def test_a_heading_error_turns_the_belts_at_most_turn_fb_max(ctrl):
    """However far the heading is off, the feedback asks the belts for at most ``turn_fb_max`` (as an
    ideal differential drive) on top of the plan's feed-forward, in the direction that mends it (the
    traction limit, which may scale the belts down further, off)."""
    base = _inputs(pd_dot=np.tile([0.4, 0.0, 0.0], 6), slip_gain=0.0)
    ends = base["pd"].reshape(6, 3)
    halves = []
    for angle in (0.01, 0.2, 0.8):
        c, s = np.cos(angle), np.sin(angle)
        turned = base["pos"] + (ends - base["pos"]) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
        u = _u(ctrl, pd=turned.ravel(), pd_s=base["pd_s"], sd_max=1.0, sd=1.0, slip_gain=0.0)
        halves.append((u[0] - u[1]) / 2)  # the right belt faster: a left turn, towards the plan
    assert 0.0 < halves[0] < halves[1] < halves[2] <= P.turn_fb_max * P.B / 2


def _u(ctrl, **over) -> np.ndarray:
    return np.array(ctrl(**_inputs(**over))["u"]).ravel()


def test_on_plan_the_command_is_the_feed_forward(ctrl):
    u = _u(ctrl)
    np.testing.assert_allclose(u[:2], [0.4, 0.4], atol=1e-9)
    np.testing.assert_allclose(u[2:], 0.0, atol=1e-9)


def test_measured_slip_and_the_law_below_v_eps(ctrl):
    out = ctrl(**_inputs(vel=np.array([0.3, 0.0, 0.0]), rho_f=np.zeros(2)))
    # ground 0.3 under belts at 0.4: slip 0.25 on each side, filtered with slip_alpha
    np.testing.assert_allclose(np.array(out["rho_f_next"]).ravel(), P.slip_alpha * 0.25, rtol=1e-12)
    belt = np.array([0.01, -0.02])  # both below v_eps: the slip law stands in
    out = ctrl(**_inputs(belt=belt, vel=np.zeros(3)))
    law = np.array(kin.slip_ratios(P, belt)).ravel()
    np.testing.assert_allclose(np.array(out["rho_f_next"]).ravel(), P.slip_alpha * law, rtol=1e-12, atol=1e-15)


def test_traction_limit_caps_belts_only_when_compensating(ctrl):
    stuck = {"vel": np.zeros(3), "pd_dot": np.tile([0.8, 0.0, 0.0], 6)}  # ground speed 0
    on = _u(ctrl, **stuck)
    off = _u(ctrl, slip_gain=0.0, **stuck)
    assert np.max(np.abs(on[:2])) <= P.belt_slip_max + 1e-9  # ground speed 0: belts at most belt_slip_max
    assert np.max(np.abs(off[:2])) > 2 * P.belt_slip_max


def test_the_traction_limit_leads_a_lagging_belt_to_its_allowed_speed(ctrl):
    """From rest, the command leads the belt by as much as the drive's lag takes off in one step, so
    that the belt itself, not only its command, reaches ``belt_slip_max`` over the ground; a belt
    already there is commanded to it."""
    rest = {"vel": np.zeros(3), "pd_dot": np.tile([0.8, 0.0, 0.0], 6)}
    reach = 1.0 - np.exp(-0.02 / P.belt_lag)
    u = _u(ctrl, belt=np.zeros(2), **rest)
    np.testing.assert_allclose(u[:2], P.belt_slip_max / reach, rtol=1e-9)
    # the simulated drive (its lag integrated over the physics steps of one control step) brings the
    # belt there, to the discretisation's error
    belt, drive = np.zeros(2), Actuation.for_model(P)
    for _ in range(PHYSICS_HZ // RATE_HZ):
        belt = drive.belt_after(belt, u[:2], 1.0 / PHYSICS_HZ)
    np.testing.assert_allclose(belt, P.belt_slip_max, rtol=0.03)
    there = _u(ctrl, belt=np.full(2, P.belt_slip_max), **rest)
    np.testing.assert_allclose(there[:2], P.belt_slip_max, rtol=1e-9)


def test_belts_saturate_together_and_flippers_each_on_its_own(ctrl):
    u = _u(ctrl, pd_dot=np.tile([5.0, 0.0, 0.0], 6), slip_gain=0.0)
    assert np.max(np.abs(u[:2])) == pytest.approx(P.v_track_max)
    assert np.max(np.abs(u[2:])) <= P.flipper_rate_max + 1e-12
    # one end point asked to rise far faster than its flipper turns: that flipper at its limit, the
    # belts at the plan's speed (scaling the whole command by that flipper would stop them)
    lift = np.tile([0.4, 0.0, 0.0], 6)
    lift[2] = 8.0
    u = _u(ctrl, pd_dot=lift, sd_max=1.0, sd=1.0, slip_gain=0.0)
    assert np.max(np.abs(u[2:])) == pytest.approx(P.flipper_rate_max)
    assert np.mean(u[:2]) > 0.3


def test_inclination_damper_pushes_tracks_back_into_the_band(ctrl):
    theta = drive_theta(P).copy()
    theta[1] += (P.incl_max + 0.2) - (theta[0] + theta[1] + P.delta)  # leg 1 tipped 0.2 rad past the bound
    # on plan in that pose: the least-squares law alone asks leg 1 for no rate at all
    u = _u(ctrl, theta=theta, slip_gain=0.0, pd_dot=np.zeros(18), vel=np.zeros(3), belt=np.zeros(2))
    np.testing.assert_allclose(u[3:], 0.0, atol=1e-9)
    assert u[2] == pytest.approx(-P.incl_gain * 0.2, rel=1e-9)  # the damper drives it back


def test_lateral_steer_turns_towards_the_plan(ctrl):
    from dataclasses import replace

    from models.sixtrack import build

    no_steer = build(replace(P, K_lat=0.0)).controllers[0].function
    base = _inputs()
    x = dict(base, pd=base["pd"] + np.tile([0.0, 0.05, 0.0], 6))  # the plan lies 5 cm to the left
    with_term = np.array(ctrl(**x)["u"]).ravel()
    without = np.array(no_steer(**x)["u"]).ravel()
    # the steering term adds a left turn (right belt faster) on top of what the law does alone
    assert (with_term[0] - with_term[1]) - (without[0] - without[1]) > 0.01
