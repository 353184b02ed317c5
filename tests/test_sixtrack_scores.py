"""The six-track run scores: errors against the plan, the ICR offset, settling, slip windows, load share."""

from __future__ import annotations

import numpy as np
import pytest

from models.sixtrack.params import load_params
from sim.sixtrack import run as runner
from sim.sixtrack.planner import Plan
from sim.terrain import Terrain

P = load_params()


def test_scores_interpolate_the_plan_between_route_samples():
    """The CoM's foot on the route falls between samples: the plan is scored there, not at the nearest
    sample (which would add up to half a sample spacing of error along the route)."""
    plan = Plan(P, Terrain((), (-6.0, 16.0, -6.0, 6.0)).height_map(), np.array([[0.0, 0.0], [10.0, 0.0]]))
    ds = plan.cfg.ds
    for frac in (0.0, 0.3, 0.5, 0.99):
        x = 5.0 + frac * ds
        k = plan.nearest(np.array([x, 0.1]))
        j, a = plan.foot(k, np.array([x, 0.1, 0.4]))
        assert plan.s[j] + a * ds == pytest.approx(x - plan.xy[0, 0], abs=1e-9)
    j, a = plan.foot(len(plan.s) - 1, np.array([20.0, 0.0, 0.4]))  # past the end: the last sample
    assert (j, a) == (len(plan.s) - 2, 1.0)


def test_icr_offset_and_settling_are_measured_from_the_log():
    """The metrics' ICR fit recovers a known offset from a log whose sideways speed is -x * yaw rate,
    and the flat-part figures count only from the first second with every flipper error under 0.02 m."""
    n, x_icr = 400, 0.23
    t = np.arange(n) / runner.RATE_HZ
    yaw = 0.1 * t
    w = np.full(n, 0.1)
    fwd, side = 0.5, -x_icr * 0.1
    vel = np.column_stack([fwd * np.cos(yaw) - side * np.sin(yaw), fwd * np.sin(yaw) + side * np.cos(yaw), np.zeros(n)])
    err = np.where(t < 2.0, 0.04, 0.01)  # converged (< 0.05 m) from the start, settled (< 0.02 m) at t = 2 s
    ends_des = np.zeros((n, 6, 3))
    ends = ends_des.copy()
    ends[:, :, 2] = err[:, None]
    zeros = np.zeros(n)
    log = runner.Log(
        t=t,
        pos=np.zeros((n, 3)),
        rpy=np.column_stack([zeros, zeros, yaw]),
        vel=vel,
        omega_z=w,
        theta=np.zeros((n, 12)),
        cmd=np.zeros((n, 8)),
        ends=ends,
        ends_des=ends_des,
        com_des=np.zeros((n, 3)),
        slip=np.zeros((n, 6, 2)),
        scrub=np.zeros((n, 6)),
        load=np.zeros((n, 6)),
        status=np.zeros(n, dtype=int),
        compute_s=np.zeros(n),
        s_route=zeros,
        route_idx=np.zeros(n, dtype=int),
        inputs=[],
    )
    assert runner.icr_ahead(log) == pytest.approx(x_icr)
    plan = Plan(P, Terrain((), (-6.0, 16.0, -6.0, 6.0)).height_map(), np.array([[0.0, 0.0], [10.0, 0.0]]))
    m = runner.score(log, plan, finished_at=None, tipped=False)
    assert m["settled_s"] == pytest.approx(2.0)
    assert m["converged_s"] == 0.0
    assert m["flat_flipper_err_max_m"] == pytest.approx(0.01)
    log.omega_z[:] = 0.0
    assert runner.icr_ahead(log) is None  # no turn: nothing to fit


def test_the_worst_slip_window_reports_the_flipper_scrub_in_it():
    """The window of the max slip norm, found among windows with more slip but less scrub elsewhere:
    its end time, slip norm and scrub norm, each the RMS over the six tracks of a 1 s distance."""
    rate = runner.RATE_HZ
    n = 10 * rate
    t = np.arange(n) / rate
    slip, scrub = np.zeros((n, 6, 2)), np.zeros((n, 6))
    slip[rate : 2 * rate, 0:2, 0] = 0.1  # 1-2 s: two front tracks slip at 0.1 m/s, no scrub
    scrub[2 * rate : 3 * rate] = 0.5  # 2-3 s: scrub, in a window that is not the worst
    slip[5 * rate : 6 * rate, 4:6, 0] = [0.3, -0.3]  # 5-6 s: the rear tracks, opposite ways ...
    scrub[5 * rate : 6 * rate, 4:6] = [0.2, -0.2]  # ... two thirds of it from their flippers
    slip[:, :, 1] = 1.0  # slip across the belts is the skid norm's, not this one's
    slip_norm, _ = runner.slip_norms(slip)
    w = runner.worst_slip_window(t, slip_norm, runner.window_norm(scrub))
    assert w["t_end_s"] == pytest.approx(6.0 - 1.0 / rate)
    assert w["slip_norm_m"] == pytest.approx(np.sqrt(2 * 0.3**2 / 6))
    assert w["scrub_norm_m"] == pytest.approx(np.sqrt(2 * 0.2**2 / 6))
    # a log shorter than a window: one window, the whole log
    short = runner.worst_slip_window(t[:10], np.array([0.01]), runner.window_norm(np.full((10, 6), 0.1)))
    assert short == pytest.approx({"t_end_s": t[9], "slip_norm_m": 0.01, "scrub_norm_m": 10 * 0.1 / rate})


def test_the_still_slip_norm_is_the_worst_slip_where_the_flippers_do_not_scrub():
    """The max slip norm over the windows whose scrub norm is under the limit: a bigger slip in a
    window the flippers scrub in is left out; a log in which they scrub throughout has none."""
    rate = runner.RATE_HZ
    n = 10 * rate
    slip, scrub = np.zeros((n, 6, 2)), np.zeros((n, 6))
    slip[1 * rate : 2 * rate, :, 0] = 0.02  # 1-2 s: the belts slip, the flippers are still
    slip[5 * rate : 6 * rate, :, 0] = 0.05  # 5-6 s: more slip, with the flippers scrubbing
    scrub[5 * rate : 6 * rate] = 0.05
    slip_norm, _ = runner.slip_norms(slip)
    assert slip_norm.max() == pytest.approx(0.05)
    assert runner.still_slip_norm(slip_norm, runner.window_norm(scrub)) == pytest.approx(0.02)
    # just under the limit still counts; the limit itself does not
    scrub[1 * rate : 2 * rate] = 0.999 * runner.STILL_SCRUB_M
    assert runner.still_slip_norm(slip_norm, runner.window_norm(scrub)) == pytest.approx(0.02)
    scrub[1 * rate : 2 * rate] = runner.STILL_SCRUB_M
    assert runner.still_slip_norm(slip_norm, runner.window_norm(scrub)) < 0.02
    assert runner.still_slip_norm(slip_norm, runner.window_norm(np.full((n, 6), 0.05))) is None


def test_load_share_is_each_pairs_part_of_the_ground_force_while_touching():
    load = np.array(
        [
            [100.0, 100.0, 0.0, 0.0, 100.0, 100.0],  # front and rear: half each
            [0.0, 0.0, 300.0, 100.0, 0.0, 0.0],  # centre only
            [0.0] * 6,  # airborne: not counted
        ]
    )
    share = runner.load_share(load)
    assert share == pytest.approx({"front": 0.25, "middle": 0.5, "rear": 0.25})
    assert runner.load_share(np.zeros((3, 6))) == {"front": 0.0, "middle": 0.0, "rear": 0.0}
