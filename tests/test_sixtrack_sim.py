"""The six-track closed loop in PyBullet: terrain, planner, belt physics, and an end-to-end run."""

from __future__ import annotations

import json
import math

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from models.sixtrack.params import load_params
from sim.sixtrack import run as runner
from sim.sixtrack.controllers import belts
from sim.sixtrack.planner import Plan, PlanConfig, centre_tilted_theta, drive_theta, smooth_route, wheel_bottoms
from sim.sixtrack.robot import Actuation, SixTrackSim
from sim.terrain import Prism, Terrain, TerrainError, block, ramp, slab_with_holes
from sim.world import World
from tests.conftest import record

P = load_params()


# --- terrain ------------------------------------------------------------------------------------


def test_malformed_prisms_are_refused():
    with pytest.raises(TerrainError, match="convex"):
        Prism(((0, 0), (1, 1), (1, 0), (0, 1)), (1.0, 0.0, 0.0), 0.0)  # self-crossing
    with pytest.raises(TerrainError, match="above the bottom"):
        Prism(((0, 0), (1, 0), (1, 1)), (-1.0, 0.0, 0.0), 0.0)
    with pytest.raises(TerrainError, match="finite"):
        Prism(((0, 0), (1, math.nan), (1, 1)), (1.0, 0.0, 0.0), 0.0)


def test_height_map_of_blocks_ramps_and_holes():
    hole = (2.0, 2.8, -1.0, 1.0)
    terrain = Terrain(
        (*slab_with_holes((-1.0, 6.0, -2.0, 2.0), [hole]), ramp(4.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.5, floor=-0.5)),
        (-1.0, 6.0, -2.0, 2.0),
        floor=-0.4,
    )
    x = np.array([0.0, 2.4, 2.4, 4.5, 5.5])
    y = np.array([0.0, 0.0, 1.5, 0.0, 0.0])
    np.testing.assert_allclose(terrain.height(x, y), [0.0, -0.4, 0.0, 0.25, 0.0], atol=1e-12)
    hm = terrain.height_map(0.05)
    closed = hm.closing(0.5)  # the 0.8 m gap is bridged, the ramp is kept
    assert float(closed.sample(2.4, 0.0)) == pytest.approx(0.0, abs=1e-9)
    assert float(closed.sample(4.5, 0.0)) == pytest.approx(0.25, abs=0.03)
    env = hm.cone_envelope(1.0, 1.0)  # the hole becomes a V no deeper than the slope allows
    assert -0.41 < float(env.sample(2.4, 0.0)) < -0.3


# --- planner --------------------------------------------------------------------------------------


def test_plan_on_flat_ground_keeps_the_drive_pose_heights():
    terrain = Terrain((), (-2.0, 12.0, -3.0, 3.0))
    plan = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [10.0, 0.0]]))
    z = plan.ends[len(plan.s) // 2, :, 2]
    np.testing.assert_allclose(z, plan.height + plan.ends_b[:, 2], atol=1e-9)
    np.testing.assert_allclose(plan.com[:, 2], plan.height, atol=1e-9)
    assert plan.v.max() == pytest.approx(plan.cfg.v_flat)


def test_plan_rises_before_a_step_and_slows_down_for_it():
    terrain = Terrain((block(8.0, 0.0, 6.0, 4.0, 0.3),), (-2.0, 16.0, -3.0, 3.0))
    plan = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [15.0, 0.0]]))
    front = plan.ends[:, 0, :]
    before_edge = (front[:, 0] > 4.8) & (front[:, 0] < 5.0)  # step edge at x = 5
    assert np.all(front[before_edge, 2] > plan.height + plan.ends_b[0, 2] + 0.05)
    at_edge = (plan.xy[:, 0] > 3.0) & (plan.xy[:, 0] < 5.5)  # the footprint straddles the edge
    assert np.min(plan.v[at_edge]) == pytest.approx(plan.cfg.v_obstacle)
    assert np.min(plan.tilt[at_edge, 1]) < -0.1  # nose up while climbing (negative pitch)
    k_top = int(np.argmin(np.abs(plan.xy[:, 0] - 8.0)))
    assert plan.flat[k_top] and plan.v[k_top] > plan.cfg.v_obstacle  # on top of a long step: flat again
    assert plan.tilt[k_top, 1] == pytest.approx(0.0, abs=1e-9)
    # the step ends at x = 11: with the CoM 1.2 m past it, the rear tracks are still coming down
    k_down = int(np.argmin(np.abs(plan.xy[:, 0] - 12.2)))
    assert plan.v[k_down] == pytest.approx(plan.cfg.v_obstacle)


def test_snapshots_are_taken_on_the_obstacles():
    """One frame after the start, the others inside the stretches that are not flat, shared by length."""
    terrain = Terrain((block(5.0, 0.0, 1.0, 4.0, 0.2), block(16.0, 0.0, 4.0, 4.0, 0.2)), (-2.0, 24.0, -3.0, 3.0))
    plan = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [22.0, 0.0]]))
    points = runner.snapshot_points(plan, frames=6)
    assert len(points) == 6 and points == sorted(points)
    assert points[0] == pytest.approx(0.03 * plan.length)
    k = np.searchsorted(plan.s, points[1:])
    assert not np.any(plan.flat[k]), "every obstacle frame lies where the ground is not flat"
    # two stretches: the short step's, and the long step's up and down edges with its flat top between
    near_first = [s for s in points[1:] if s < 10.0]
    assert 1 <= len(near_first) < 5
    # a step right after the start of a long route: its frame comes before the one at 3 % of the route
    step_first = Terrain((block(0.6, 0.0, 0.4, 4.0, 0.1),), (-3.0, 62.0, -3.0, 3.0))
    early = runner.snapshot_points(Plan(P, step_first.height_map(), np.array([[0.0, 0.0], [60.0, 0.0]])), frames=6)
    assert early == sorted(early) and early[0] < 0.03 * 60.0 < early[-1]
    flat_only = Plan(P, Terrain((), (-2.0, 12.0, -3.0, 3.0)).height_map(), np.array([[0.0, 0.0], [10.0, 0.0]]))
    np.testing.assert_allclose(np.diff(runner.snapshot_points(flat_only, frames=4)), flat_only.length / 4)


def test_snapshot_strip_needs_one_label_per_frame(tmp_path):
    from sim.sixtrack import plots

    with pytest.raises(ValueError, match="2 snapshots but 1 labels"):
        plots.snapshot_strip([tmp_path / "a.png", tmp_path / "b.png"], tmp_path / "strip.png", ["only one"])


def _heading(xy: np.ndarray) -> np.ndarray:
    d = np.gradient(xy, axis=0)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def test_route_heading_has_no_kinks_and_keeps_its_ends():
    """Closely spaced waypoints (a polygon round a circle) and Bezier corners give a heading with steps
    at every vertex; the low-pass along the route leaves a curvature that changes gradually, and the
    route still starts and ends at the first and last waypoints."""
    ds = 0.02
    a = np.linspace(0.0, np.pi, 14)  # 13 chords of 0.97 m round a 4 m half circle
    way = np.column_stack([4.0 * np.sin(a), 4.0 - 4.0 * np.cos(a)])
    way = np.vstack([[-3.0, 0.0], way, [-3.0, 8.0]])
    raw, smooth = smooth_route(way, ds, corner=0.1), smooth_route(way, ds, corner=0.1, smooth=0.4)
    jump = {
        name: float(np.max(np.abs(np.diff(np.gradient(_heading(r), ds))))) / ds
        for name, r in [("raw", raw), ("smooth", smooth)]
    }
    assert jump["raw"] > 10 * jump["smooth"], jump
    kappa = np.abs(np.gradient(_heading(smooth), ds))
    assert np.max(kappa) < 1.0 / 3.5  # no sharper than the 4 m circle by much
    np.testing.assert_allclose(smooth[0], way[0], atol=1e-9)
    assert np.linalg.norm(smooth[-1] - way[-1]) < ds


def test_plan_speed_leaves_the_outer_belt_a_margin_on_curves():
    terrain = Terrain((), (-6.0, 16.0, -6.0, 14.0))
    a = np.linspace(0.0, np.pi, 40)
    way = np.vstack([[[-4.0, 0.0]], np.column_stack([4.0 * np.sin(a) + 8.0, 4.0 - 4.0 * np.cos(a)]), [[-4.0, 8.0]]])
    cfg = PlanConfig(v_flat=0.8, turn_rate_max=10.0, belt_use=0.9)
    plan = Plan(P, terrain.height_map(), way, cfg)
    kappa = np.abs(np.gradient(plan.psi, cfg.ds))
    outer = plan.v * (1 + kappa * P.B / 2)
    assert np.max(outer) <= cfg.belt_use * P.v_track_max * 1.02  # the curvature is smoothed for the limit
    assert np.max(plan.v) == pytest.approx(cfg.belt_use * P.v_track_max)  # v_flat above it: the cap binds


def test_plan_turns_the_heading_in_by_the_sideslip_on_curves():
    """On an arc of radius R the body's planned heading leads the tangent by icr_ahead / R (the end
    points turn in with it), while the CoM stays on the route; on the straights it is the tangent."""
    terrain = Terrain((), (-6.0, 16.0, -6.0, 14.0))
    a = np.linspace(0.0, np.pi, 60)
    way = np.vstack([[[-4.0, 0.0]], np.column_stack([6.0 * np.sin(a) + 4.0, 6.0 - 6.0 * np.cos(a)]), [[-4.0, 12.0]]])
    plans = {x: Plan(P, terrain.height_map(), way, PlanConfig(icr_ahead=x)) for x in (0.0, 0.3)}
    still, lead = plans[0.0], plans[0.3]
    np.testing.assert_allclose(lead.com[:, :2], still.com[:, :2])
    np.testing.assert_allclose(still.heading, still.psi)
    on_arc = np.abs(np.gradient(still.psi, still.cfg.ds) - 1 / 6.0) < 0.01
    on_arc &= np.roll(on_arc, -int(0.3 / still.cfg.ds))  # and still on it 0.3 m further
    assert on_arc.sum() > 500
    np.testing.assert_allclose((lead.heading - lead.psi)[on_arc], 0.3 / 6.0, rtol=0.05)
    straight = np.abs(np.gradient(still.psi, still.cfg.ds)) < 1e-6
    straight &= np.roll(straight, -int(0.3 / still.cfg.ds))
    assert straight.sum() > 200
    np.testing.assert_allclose(lead.heading[straight], lead.psi[straight], atol=1e-6)
    # the end points are the drive pose about the CoM, turned by the heading: left of the route on a left turn
    k = int(np.flatnonzero(on_arc)[len(np.flatnonzero(on_arc)) // 2])
    front, rear = 0, 4
    left = np.array([-np.sin(still.psi[k]), np.cos(still.psi[k])])
    shift = (lead.ends[k, :, :2] - still.ends[k, :, :2]) @ left
    assert shift[front] > 0.02 and shift[rear] < -0.02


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


def test_baseline_belts_keep_the_turn_when_scaled_to_the_limit():
    vr, vl = belts(P, 0.7, 0.3)
    assert max(abs(vr), abs(vl)) == pytest.approx(P.v_track_max)
    assert (vr - vl) / (vr + vl) == pytest.approx(0.3 * P.B / 2 / 0.7)  # same curvature as asked
    assert belts(P, 0.3, 0.1) == pytest.approx((0.3 + 0.1 * P.B / 2, 0.3 - 0.1 * P.B / 2))


def test_plan_takes_the_turn_pose_in_bends_on_flat_ground_only():
    """With ``turn_tilt`` the centre tracks tilt nose-up round a flat bend (eased in and out over
    ``turn_blend``), never with a track over an obstacle, and the heading lead follows the pose's
    turning centre; without it the plan is the drive pose everywhere."""
    radius = 4.0
    terrain = Terrain((block(3.0, 0.0, 1.0, 3.0, 0.2),), (-4.0, 14.0, -4.0, 12.0))  # a step on the straight
    a = np.linspace(0.0, np.pi, 60)
    arc = np.column_stack([8.0 + radius * np.sin(a), radius - radius * np.cos(a)])
    way = np.vstack([[[-2.0, 0.0]], arc, [[-2.0, 2 * radius]]])
    cfg = PlanConfig(turn_tilt=0.2, corner=0.1, climb_tilt=0.0)  # the turn pose alone
    plan = Plan(P, terrain.height_map(), way, cfg)
    plain = Plan(P, terrain.height_map(), way, PlanConfig(corner=0.1, climb_tilt=0.0))
    kappa = np.abs(np.gradient(plan.psi, cfg.ds))
    on_arc = np.abs(kappa - 1 / radius) < 0.01
    inner = on_arc & np.roll(on_arc, int(cfg.turn_blend / cfg.ds)) & np.roll(on_arc, -int(cfg.turn_blend / cfg.ds))
    assert inner.sum() > 300
    np.testing.assert_allclose(plan.centre_tilt[inner], cfg.turn_tilt)
    assert np.all(plan.centre_tilt[plan.rough] == 0.0)  # the step is crossed in the drive pose
    straight = kappa < 1e-6
    straight &= np.roll(straight, int(2 * cfg.turn_blend / cfg.ds)) & np.roll(
        straight, -int(2 * cfg.turn_blend / cfg.ds)
    )
    assert straight.sum() > 200 and np.all(plan.centre_tilt[straight] == 0.0)
    assert np.max(np.abs(np.gradient(plan.centre_tilt, cfg.ds))) <= cfg.turn_tilt / cfg.turn_blend * 1.01
    # in the pose the centre tracks' leading ends rise, and their trailing ends carry the body higher
    k = int(np.flatnonzero(inner)[inner.sum() // 2])
    lift = plan.clearance[k] - plain.clearance[k]
    assert lift[2] > 0.08 and lift[3] > 0.08 and 0.005 < lift[0] < 0.05
    np.testing.assert_allclose(plan.heading[inner] - plan.psi[inner], cfg.turn_icr_ahead / radius, rtol=0.05)
    # a bend right after an obstacle (the circuit's east bend, after its trench) is taken in the pose
    # as soon as the last track has left the obstacle, inside the slow margin around it
    circuit = runner.plan_for(runner.scenario("circuit"))
    margin = ~circuit.flat & ~circuit.rough
    assert np.max(circuit.centre_tilt[margin]) > 0.25 * circuit.cfg.turn_tilt
    assert np.max(circuit.centre_tilt[circuit.rough]) <= 0.0  # over obstacles: the drive or climb pose
    # off (the default): the drive pose's clearances everywhere (with the climb pose off too)
    assert np.all(plain.centre_tilt == 0.0)
    np.testing.assert_allclose(
        plain.clearance, np.broadcast_to(plain.height + plain.ends_b[:, 2], plain.clearance.shape)
    )


def _track_x(legs: slice) -> tuple[float, float, float]:
    """Body-frame x of the rearmost wheel, the mean of the wheels and the foremost wheel of the tracks
    ``legs`` (4:6 rear, 2:4 centre) in the drive pose."""
    x = wheel_bottoms(P, drive_theta(P)).reshape(6, -1, 3)[legs, :, 0]
    return float(np.min(x)), float(np.mean(x)), float(np.max(x))


def test_plan_takes_the_climb_pose_while_a_step_face_is_under_the_rear_half():
    """The centre tracks tilt nose-down (``climb_tilt``) while the ground rises across a step face from
    under the rear tracks to under the centre tracks, on both track lines; never on a slope, nor at a
    step under one side only, nor on the way down, nor once the machine is on top."""
    way = np.array([[0.0, 0.0], [12.0, 0.0]])
    face = 5.0
    hmap = Terrain((block(face + 1.0, 0.0, 2.0, 3.0, 0.3),), (-2.0, 14.0, -3.0, 3.0)).height_map()
    step = Plan(P, hmap, way)
    cfg = step.cfg
    rear_end, rear_mid, _ = _track_x(slice(4, 6))
    _, centre_mid, centre_end = _track_x(slice(2, 4))
    x = step.xy[:, 0]
    # whole tilt: the centre tracks' middles on top, the rear tracks' middles a climb height's worth of
    # envelope (at ramp_slope) below it, and the smoothing's reach away from either end of that
    on = (x > face - centre_mid + 2 * cfg.climb_smooth) & (
        x < face - cfg.climb_height / cfg.ramp_slope - rear_mid - 2 * cfg.climb_smooth
    )
    assert on.sum() >= 5
    np.testing.assert_allclose(step.centre_tilt[on], -cfg.climb_tilt)
    # none while the face is ahead of the centre tracks or behind the rear ones (the smoothing's reach
    # and the height map's cell aside), which leaves out the whole of the way down the far side at x = 7
    reach = 2 * cfg.climb_smooth + step.hmap.res
    off = (x < face - centre_end - reach) | (x > face - rear_end + reach)
    assert np.all(step.centre_tilt[off] == 0.0)
    assert np.all(step.centre_tilt <= 0.0)
    # in the pose the centre tracks' leading ends come down towards the ground
    k = int(np.flatnonzero(on)[on.sum() // 2])
    drop = step.clearance[0, 2:4] - step.clearance[k, 2:4]
    assert np.all(drop > 0.5 * P.T / 2 * np.sin(cfg.climb_tilt))
    for prisms in (
        (  # a 30 degree slope up onto a plateau
            ramp(4.0, 0.0, 0.0, 0.35 / math.tan(math.radians(30.0)), 3.0, 0.0, 0.35, floor=-0.5),
            block(4.0 + 0.35 / math.tan(math.radians(30.0)) + 3.0, 0.0, 6.0, 3.0, 0.35),
        ),
        (block(face + 1.0, 0.75, 2.0, 1.5, 0.3),),  # a step under the left tracks only
        (),  # flat ground
    ):
        plan = Plan(P, Terrain(prisms, (-2.0, 14.0, -3.0, 3.0)).height_map(), way)
        assert np.all(plan.centre_tilt == 0.0)
    assert np.all(Plan(P, hmap, way, PlanConfig(climb_tilt=0.0)).centre_tilt == 0.0)


def test_in_the_climb_pose_the_rear_tracks_keep_a_share_of_the_weight():
    """Parked with its centre tracks on a step and its rear tracks below it, in the drive pose the
    machine rests on its centre tracks; with them nose-down, the rear tracks carry more of it."""
    terrain = Terrain((block(6.4, 0.0, 6.0, 3.0, 0.3),), (-2.0, 12.0, -3.0, 3.0))  # near face at x = 3.4
    height = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [10.0, 0.0]])).height
    dt = 1.0 / runner.PHYSICS_HZ
    figures: dict[str, dict[str, float]] = {}
    climb_pose = centre_tilted_theta(P, np.array([-PlanConfig().climb_tilt]))[0]
    _, _, rear_lead = _track_x(slice(4, 6))
    for name, theta in (("drive", drive_theta(P)), ("climb", climb_pose)):
        for x in (3.5, 3.7):
            with World(terrain, dt) as world:
                robot = SixTrackSim(world.client, P, (x, 0.0, 0.3 + height + 0.08), 0.0, theta)
                _drive(world, robot, 0.0, 0.0, 2.0)
                load = []
                for _ in range(50):
                    _drive(world, robot, 0.0, 0.0, 0.02)
                    load.append(robot.load.copy())
                state = robot.state(0.0)
            share = np.add.reduceat(np.mean(load, axis=0), [0, 2, 4]) / robot.weight
            assert state.pos[0] + rear_lead < 3.4 < state.pos[0]  # rear tracks below, centre on top
            figures[f"{name}_{x}"] = {"centre_share": float(share[1]), "rear_share": float(share[2])}
    record("sixtrack_climb_pose", figures)
    for x in (3.5, 3.7):
        drive, climb = figures[f"drive_{x}"], figures[f"climb_{x}"]
        assert drive["rear_share"] < 0.12 < 0.15 < climb["rear_share"]
        assert climb["rear_share"] > 2.0 * drive["rear_share"]


def test_plan_pitches_the_body_as_the_machine_rests_on_a_steps_edge():
    """Across a step's edge the planned pitch is the one the simulated machine settles at when parked
    there (PyBullet, belts still): nose-up with its rear tracks below the step, level once on top."""
    terrain = Terrain((block(6.4, 0.0, 6.0, 3.0, 0.3),), (-2.0, 12.0, -3.0, 3.0))  # near face at x = 3.4
    plan = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [10.0, 0.0]]))
    dt = 1.0 / runner.PHYSICS_HZ
    figures = {}
    for x in (3.2, 3.9, 4.1):
        k = int(np.argmin(np.abs(plan.xy[:, 0] - x)))
        with World(terrain, dt) as world:
            robot = SixTrackSim(world.client, P, (x, 0.0, 0.3 + plan.height + 0.05), 0.0, drive_theta(P))
            _drive(world, robot, 0.0, 0.0, 2.0)
            figures[str(x)] = {"plan_pitch": float(plan.tilt[k, 1]), "parked_pitch": float(robot.state(0.0).rpy[1])}
    record("sixtrack_resting_pitch", figures)
    for f in figures.values():
        assert f["plan_pitch"] == pytest.approx(f["parked_pitch"], abs=0.03)
    assert figures["3.2"]["plan_pitch"] < -0.15


def test_plan_slows_down_where_the_flippers_could_not_keep_up():
    """With ``flipper_use`` the planned end points never move over the body faster than that share of
    the flippers' rate limit allows; without it they do at a short step, and only there is it slower."""
    terrain = Terrain((block(4.0, 0.0, 1.2, 3.0, 0.3),), (-2.0, 12.0, -3.0, 3.0))
    way = np.array([[0.0, 0.0], [10.0, 0.0]])
    fast = Plan(P, terrain.height_map(), way, PlanConfig(v_obstacle=0.65, flipper_use=0.0))
    held = Plan(P, terrain.height_map(), way, PlanConfig(v_obstacle=0.65, flipper_use=0.5))
    reach = P.flipper_rate_max * P.T / 2  # end point speed over the body at the full flipper rate

    def share(plan: Plan) -> np.ndarray:
        """Per sample, the share of the flippers' rate the plan asks for (finite differences)."""
        body = []
        for k in range(len(plan.s)):  # end points in the body frame: R(heading, pitch, roll)^T (p - com)
            rot = Rotation.from_euler("ZYX", [plan.heading[k], plan.tilt[k, 1], plan.tilt[k, 0]]).as_matrix()
            body.append((plan.ends[k] - plan.com[k]) @ rot)
        speed = np.linalg.norm(np.diff(np.array(body), axis=0), axis=2) / np.diff(plan.t)[:, None]
        return np.max(speed, axis=1) / reach

    assert np.max(share(fast)) > 0.6
    assert np.max(share(held)) < 0.55
    assert held.duration > fast.duration
    far = (held.xy[:, 0] < 0.5) | (held.xy[:, 0] > 7.5)  # flat and away from the step
    far[:30] = far[-30:] = False
    np.testing.assert_allclose(held.v[far], fast.v[far])


def test_feed_forward_leaves_the_bodys_planned_roll_and_pitch_to_the_terrain():
    """``Plan.at``'s ``pd_dot`` is the end points' planned velocity less the share the body's planned
    roll and pitch give them (the controller's inputs do not tip the body); yaw stays in, as the belts
    turn the body. Checked against an independent computation of the body's rotation rate (scipy)."""
    run = 0.35 / math.tan(math.radians(30.0))
    prisms = (
        ramp(2.0, 0.0, 0.0, run, 3.0, 0.0, 0.35, floor=-0.5),  # pitch: a 30 degree ramp onto a plateau
        block(2.0 + run + 1.5, 0.0, 3.0, 3.0, 0.35),
        block(8.5, 0.9, 1.5, 1.2, 0.2),  # roll: a step under the left tracks only
    )
    terrain = Terrain(prisms, (-2.0, 16.0, -4.0, 6.0))
    way = np.array([[0.0, 0.0], [11.0, 0.0], [14.0, 3.0]])  # then a bend on flat ground: yaw
    plan = Plan(P, terrain.height_map(), way, PlanConfig(corner=1.5, climb_tilt=0.0))
    rot = Rotation.from_euler("ZYX", np.column_stack([plan.heading, plan.tilt[:, 1], plan.tilt[:, 0]]))
    dt = np.diff(plan.t)
    omega = (rot[1:] * rot[:-1].inv()).as_rotvec() / dt[:, None]  # world frame
    z_b = rot[:-1].as_matrix()[:, :, 2]
    tip = omega - np.sum(omega * z_b, axis=1, keepdims=True) * z_b
    mid = 0.5 * (plan.ends[1:] + plan.ends[:-1]) - 0.5 * (plan.com[1:] + plan.com[:-1])[:, None, :]
    planned = np.diff(plan.ends, axis=0) / dt[:, None, None]
    expected = planned - np.cross(tip[:, None, :], mid)
    got = np.array([plan.at(0.5 * (a + b))[1].reshape(6, 3) for a, b in zip(plan.t[:-1], plan.t[1:], strict=True)])
    np.testing.assert_allclose(got, expected, atol=1e-9)
    tipping = np.linalg.norm(tip, axis=1)
    # the course tips the body in both ways, and there the feed-forward differs from the plan's velocity
    on_ramp, on_step = plan.xy[:-1, 0] < 6.0, (plan.xy[:-1, 0] > 6.0) & (plan.xy[:-1, 0] < 11.0)
    assert np.max(tipping[on_ramp]) > 0.05
    assert np.max(np.max(np.abs(got - planned), axis=(1, 2))[on_ramp]) > 0.05
    assert np.max(tipping[on_step]) > 0.05
    # in the bend on flat ground nothing tips: the feed-forward is the plan's velocity, turn included
    level = tipping < 1e-12
    assert np.any(level & (plan.xy[:-1, 0] > 11.5))
    np.testing.assert_allclose(got[level], planned[level], atol=1e-12)
    turning = np.abs(np.diff(plan.heading)) > 1e-4
    assert np.any(level & turning)
    assert np.all(plan.at(plan.duration + 1.0)[1] == 0.0)


def test_the_simulated_machine_has_the_models_limits():
    act = Actuation.for_model(P)
    assert (act.track_speed_max, act.flipper_rate_max) == (P.v_track_max, P.flipper_rate_max)


# --- belt physics -----------------------------------------------------------------------------------


def _robot(terrain: Terrain, dt: float = 1.0 / runner.PHYSICS_HZ):
    world = World(terrain, dt)
    robot = SixTrackSim(world.client, P, (0.0, 0.0, 0.33), 0.0, drive_theta(P))
    for _ in range(250):
        robot.pre_step(dt)
        world.step()
    return world, robot


def _drive(world: World, robot: SixTrackSim, vr: float, vl: float, seconds: float) -> None:
    robot.command(vr, vl, np.zeros(6))
    for _ in range(int(seconds / world.dt)):
        robot.pre_step(world.dt)
        world.step()


def test_belt_model_holds_still_drives_straight_and_skids_in_turns():
    world, robot = _robot(Terrain((), (-5, 25, -10, 10)))
    with world:
        s0 = robot.state(0.0)
        _drive(world, robot, 0.0, 0.0, 2.0)
        s1 = robot.state(2.0)
        creep = float(np.linalg.norm(s1.pos[:2] - s0.pos[:2]))
        assert creep < 2e-3, f"the parked robot crept {creep:.4f} m in 2 s"
        # parked, the ground carries the whole weight; in the drive pose the tilted front and rear
        # tracks reach lower than the flat centre ones, so the machine stands on those four
        weight = robot.weight
        assert float(np.sum(s1.load)) == pytest.approx(weight, rel=0.01)
        assert float(np.sum(s1.load[2:4])) < 0.05 * weight
        assert min(s1.load[[0, 1, 4, 5]]) > 0.15 * weight
        _drive(world, robot, 0.5, 0.5, 4.0)
        s2 = robot.state(6.0)
        assert s2.vel[0] == pytest.approx(0.5, abs=0.02)  # no slip when driving straight on flat ground
        _drive(world, robot, 0.6, 0.2, 4.0)
        s3 = robot.state(10.0)
        ideal = (0.6 - 0.2) / P.B
        yaw_rate = float(s3.omega_body[2])
        assert 0.1 * ideal < yaw_rate < 0.9 * ideal  # skid steering turns, slower than the ideal drive
        assert float(np.max(np.abs(s3.slip))) > 0.05  # and the skid shows up as belt slip
    record("sixtrack_belt_model", {"parked_creep_m": creep, "yaw_rate": yaw_rate, "ideal_yaw_rate": ideal})


def test_in_the_turn_pose_the_machine_stands_and_turns_on_its_centre_tracks():
    """The pose the plan takes in bends: parked, the centre tracks carry the machine; under the same
    belt command it turns faster than in the drive pose and its belts slip less."""
    figures = {}
    for name, theta in (("drive", drive_theta(P)), ("turn", centre_tilted_theta(P, np.array([0.2]))[0])):
        dt = 1.0 / runner.PHYSICS_HZ
        world = World(Terrain((), (-5, 25, -10, 10)), dt)
        robot = SixTrackSim(world.client, P, (0.0, 0.0, 0.36), 0.0, theta)
        with world:
            _drive(world, robot, 0.0, 0.0, 1.0)
            parked = robot.state(1.0)
            _drive(world, robot, 0.6, 0.2, 4.0)
            slip, yaw_rate = [], []
            for _ in range(100):  # two seconds of the turn
                _drive(world, robot, 0.6, 0.2, 0.02)
                st = robot.state(0.0)
                slip.append(st.slip[:, 0])
                yaw_rate.append(st.omega_body[2])
            figures[name] = {
                "centre_load_share": float(np.sum(parked.load[2:4]) / robot.weight),
                "yaw_rate": float(np.mean(yaw_rate)),
                "slip_rms_mps": float(np.sqrt(np.mean(np.square(slip)))),
            }
    drive, turn = figures["drive"], figures["turn"]
    assert drive["centre_load_share"] < 0.05 and turn["centre_load_share"] > 0.8
    assert turn["yaw_rate"] > 1.4 * drive["yaw_rate"]
    assert turn["slip_rms_mps"] < 0.9 * drive["slip_rms_mps"]
    record("sixtrack_turn_pose", figures)


def test_cone_friction_is_enabled_for_the_world(monkeypatch):
    seen: dict = {}
    original = pb.setPhysicsEngineParameter

    def spy(**kwargs):
        seen.update(kwargs)
        return original(**kwargs)

    monkeypatch.setattr(pb, "setPhysicsEngineParameter", spy)
    with World(Terrain((), (-1, 1, -1, 1)), 0.004):
        assert seen.get("enableConeFriction") == 1


def test_belt_friction_force_lies_in_the_elliptic_cone(monkeypatch):
    """Push against a wall: the belts slip hard, and each track's force stays within its cone."""
    a = Actuation()
    wall = block(2.0, 0.0, 0.4, 6.0, 1.5)
    world, robot = _robot(Terrain((wall,), (-5, 10, -5, 5)))
    with world:
        _drive(world, robot, 0.3, 0.3, 4.0)
        captured: dict[int, np.ndarray] = {}
        original = pb.applyExternalForce

        def spy(body, link, force, pos, frame, physicsClientId):
            captured[link] = np.array(force)
            return original(body, link, force, pos, frame, physicsClientId=physicsClientId)

        monkeypatch.setattr(pb, "applyExternalForce", spy)
        robot.pre_step(world.dt)
        monkeypatch.undo()
        normal: dict[int, float] = {}
        for c in pb.getContactPoints(bodyA=robot.body, physicsClientId=world.client):
            if c[3] in robot.track_of_link and c[9] > 0:
                normal[c[3]] = normal.get(c[3], 0.0) + c[9]
        slip = robot.slip.copy()
    assert captured and set(captured) == set(normal)
    for link, force in captured.items():
        assert np.linalg.norm(force) <= max(a.mu_long, a.mu_lat) * min(normal[link], robot.weight) * (1 + 1e-9)
    assert float(np.max(np.abs(slip[:, 0]))) > 0.2  # pushing a wall: the belts spin


# --- closed loop --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trench_run():
    lib = runner.load_library()
    return runner.run(runner.scenario("trench"), "unified", lib, keep_inputs=True)


def test_generated_controller_crosses_the_trench(trench_run):
    metrics, _ = trench_run
    assert metrics["crossed"] and not metrics["tipped"], metrics
    assert set(metrics["status_counts"]) == {"0"}
    assert metrics["mean_flipper_err_m"] < 0.05
    # the controller's CPU time per tick is a timing, so it is recorded here, not asserted
    kept = ("time_s", "mean_flipper_err_m", "mean_com_err_m", "deadline_misses", "compute_us_median")
    record("sixtrack_trench_e2e", {k: metrics[k] for k in kept})


def test_loop_commands_equal_the_casadi_controller(trench_run, sixtrack):
    """Replay the logged sensor inputs through the CasADi function: the C loop's commands are its own."""
    _, log = trench_run
    ctrl = sixtrack.controllers[0]
    f = ctrl.function
    memory = {k: np.array(v, dtype=float) for k, v in ctrl.initial.items()}
    worst = 0.0
    for k, x in enumerate(log.inputs):
        out = f(**x, **memory)
        for mem_in, mem_out in ctrl.memory.items():
            memory[mem_in] = np.array(out[mem_out]).ravel()
        u = np.array(out["u"]).ravel()
        worst = max(worst, float(np.max(np.abs(u - log.cmd[k]))))
    assert len(log.inputs) == len(log.t) > 500
    assert worst < 1e-12, worst
    record("sixtrack_loop_vs_casadi", {"ticks": len(log.inputs), "max_abs_diff": worst})


def test_the_manual_operator_does_not_hang_on_a_short_steps_edge():
    """The short step (1.2 m) is shorter than the machine: the operator sees the drop beyond it while
    the centre tracks are still at its near edge. With the tail pushed up they get over it (the step
    spans x = 5.0 to 6.2 m); with the rear tracks flat the machine stopped with its CoM at 4.8 m."""
    metrics, log = runner.run(runner.scenario("short-step"), "manual", speed=0.5, max_time=20.0)
    assert not metrics["tipped"]
    assert log.pos[-1, 0] > 6.5, metrics["progress_m"]


def test_unknown_scenario_and_controller_are_named():
    with pytest.raises(ValueError, match="unknown six-track scenario 'moon'"):
        runner.scenario("moon")
    with pytest.raises(ValueError, match="unknown controller 'joystick'"):
        runner.make_controller("joystick", P, None, None)  # type: ignore[arg-type]


def test_cli_names_unknown_scenarios():
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "roughgen.cli", "sim", "sixtrack-moon"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2
    assert "unknown scenario 'sixtrack-moon'" in r.stderr and "sixtrack-trench" in r.stderr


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
    monkeypatch.setattr(report, "RESULT", tune_file)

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
    assert "circuit 0.18 m (plan 0.16 m)" in text and "s-curve" not in text.split("Skid-steer")[1]


def test_the_compiled_belt_model_gives_the_numpy_models_bits():
    """``belt.c`` is the numpy belt model's arithmetic in the same order: forces, loads and slips equal
    bit for bit on random contacts (several per track, tracks without any, loads above the weight)."""
    from sim.sixtrack.robot import ROW_WIDTH, belt_forces, belt_kernel

    rng = np.random.default_rng(11)
    act, kernel = Actuation.for_model(P), belt_kernel()
    for n in (1, 2, 5, 13, 30):
        for _ in range(40):
            rot = [pb.getMatrixFromQuaternion(q / np.linalg.norm(q)) for q in rng.normal(size=(n, 4))]
            rows = np.column_stack(
                [
                    rng.integers(0, 6, size=n),
                    rng.uniform(0, 3000, size=n),
                    rng.normal(size=(n, 3)),
                    rng.normal(size=(n, 3)) * rng.uniform(0.5, 2.0),
                    np.array(rot),
                    rng.normal(size=(n, 3)),
                ]
            )
            assert rows.shape == (n, ROW_WIDTH)
            args = (rows, rng.normal(size=(3, 3)), rng.normal(size=2), rng.normal(size=6), act, 1500.0)
            for ours, spec in zip(kernel(*args), belt_forces(*args), strict=True):
                assert np.array_equal(ours, spec)
    # body and belts still: all the slip along the belts is the flippers' scrub
    still = (rows, np.zeros((3, 3)), np.zeros(2), rng.normal(size=6), act, 1500.0)
    _, _, slip, scrub = kernel(*still)
    assert np.any(scrub != 0.0) and np.allclose(slip[:, 0], scrub, rtol=0.0, atol=1e-12)
    # flippers still, body and belts moving: slip, but no scrub
    _, _, slip, scrub = kernel(rows, rng.normal(size=(3, 3)), rng.normal(size=2), np.zeros(6), act, 1500.0)
    assert np.any(slip[:, 0] != 0.0) and not np.any(scrub)
    rows[0, 0] = 6.0
    with pytest.raises(ValueError, match="track index outside"):
        kernel(rows, np.zeros((3, 3)), np.zeros(2), np.zeros(6), act, 1500.0)
    with pytest.raises(ValueError, match="not \\(n, 20\\)"):
        kernel(rows[:, :19], np.zeros((3, 3)), np.zeros(2), np.zeros(6), act, 1500.0)
    with pytest.raises(ValueError, match="not 21"):
        kernel(rows, np.zeros((3, 3)), np.zeros(2), np.zeros(5), act, 1500.0)
