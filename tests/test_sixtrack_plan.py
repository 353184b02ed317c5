"""The six-track planner: poses, route, speed, heading lead, turn and climb poses, feed-forward."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from models.sixtrack.params import load_params
from sim.sixtrack import run as runner
from sim.sixtrack.controllers import belts
from sim.sixtrack.planner import Plan, PlanConfig
from sim.sixtrack.pose import centre_tilted_theta, drive_theta, wheel_bottoms
from sim.sixtrack.robot import Actuation, SixTrackSim
from sim.sixtrack.route import smooth_route
from sim.terrain import Terrain, block, ramp
from sim.world import World
from tests.conftest import record
from tests.test_sixtrack_belt import drive_for

P = load_params()


def test_plan_on_flat_ground_keeps_the_drive_pose_heights():
    terrain = Terrain((), (-2.0, 12.0, -3.0, 3.0))
    plan = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [10.0, 0.0]]))
    z = plan.ends[len(plan.s) // 2, :, 2]
    np.testing.assert_allclose(z, plan.height + plan.ends_b[:, 2], atol=1e-9)
    np.testing.assert_allclose(plan.com[:, 2], plan.height, atol=1e-9)
    # straight and flat: only the belt limit and the acceleration bind, from rest to rest
    assert plan.v.max() == pytest.approx(plan.cfg.belt_use * P.v_track_max, rel=1e-3)
    assert plan.v[0] == plan.v[-1] == pytest.approx(0.02)


def test_plan_rises_before_a_step_and_its_pace_slows_down_for_it():
    terrain = Terrain((block(8.0, 0.0, 6.0, 4.0, 0.3),), (-2.0, 16.0, -3.0, 3.0))
    plan = Plan(P, terrain.height_map(), np.array([[0.0, 0.0], [15.0, 0.0]]))
    front = plan.ends[:, 0, :]
    before_edge = (front[:, 0] > 4.8) & (front[:, 0] < 5.0)  # step edge at x = 5
    assert np.all(front[before_edge, 2] > plan.height + plan.ends_b[0, 2] + 0.05)
    at_edge = (plan.xy[:, 0] > 3.0) & (plan.xy[:, 0] < 5.5)  # the footprint straddles the edge
    top = plan.cfg.belt_use * P.v_track_max
    assert np.min(plan.v[at_edge]) < 0.85 * top  # the flippers set the pace there
    assert np.min(plan.tilt[at_edge, 1]) < -0.1  # nose up while climbing (negative pitch)
    k_top = int(np.argmin(np.abs(plan.xy[:, 0] - 8.0)))
    assert plan.flat[k_top] and plan.v[k_top] == pytest.approx(top, rel=1e-3)  # on top: flat again
    assert plan.tilt[k_top, 1] == pytest.approx(0.0, abs=1e-9)
    # the step ends at x = 11: while the tracks come down it slows again
    down = (plan.xy[:, 0] > 9.5) & (plan.xy[:, 0] < 13.0)
    assert np.min(plan.v[down]) < 0.85 * top


def test_pace_keeps_every_limit_it_is_given():
    """The profile driven in time (finite differences along the route, independent of TOPP-RA) turns
    the heading, tips the body and changes speed within the plan's limits, and it is no slower than it
    has to be: somewhere along the route the turn and the acceleration limits bind (over these steps
    the flippers bind before the body's tilt rate)."""
    terrain = Terrain((block(5.0, 0.0, 1.2, 4.0, 0.25), block(9.0, 0.9, 1.5, 1.2, 0.15)), (-2.0, 18.0, -4.0, 10.0))
    way = np.array([[0.0, 0.0], [11.0, 0.0], [15.0, 4.0]])
    cfg = PlanConfig(corner=1.5, turn_rate_max=0.1)
    plan = Plan(P, terrain.height_map(), way, cfg)
    dt = np.diff(plan.t)
    rate = {
        "turn": np.abs(np.diff(plan.heading)) / dt,
        "tilt": np.max(np.abs(np.diff(plan.tilt, axis=0)), axis=1) / dt,
        "accel": np.abs(np.diff(plan.v)) / dt,
    }
    bound = {"turn": cfg.turn_rate_max, "tilt": cfg.tilt_rate_max, "accel": cfg.accel}
    record("sixtrack_pace_limits", {k: float(np.max(v) / bound[k]) for k, v in rate.items()})
    for k, v in rate.items():
        assert np.max(v) <= 1.05 * bound[k], k  # the grid is coarser than the route's samples
    assert np.max(rate["turn"]) >= 0.8 * cfg.turn_rate_max and np.max(rate["accel"]) >= 0.8 * cfg.accel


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
    cfg = PlanConfig(turn_rate_max=10.0, belt_use=0.9)
    plan = Plan(P, terrain.height_map(), way, cfg)
    kappa = np.abs(np.gradient(plan.heading, cfg.ds))
    outer = plan.v * (1 + kappa * P.B / 2)
    assert np.max(outer) <= cfg.belt_use * P.v_track_max * 1.02
    assert np.max(outer) >= cfg.belt_use * P.v_track_max * 0.98  # and the limit binds
    on_arc = (plan.xy[:, 0] > 8.5) & (plan.xy[:, 1] > 1.0) & (plan.xy[:, 1] < 7.0)
    assert np.max(plan.v[on_arc]) < 0.9 * np.max(plan.v)  # the outer belt runs faster there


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
                drive_for(world, robot, 0.0, 0.0, 2.0)
                load = []
                for _ in range(50):
                    drive_for(world, robot, 0.0, 0.0, 0.02)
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
            drive_for(world, robot, 0.0, 0.0, 2.0)
            figures[str(x)] = {"plan_pitch": float(plan.tilt[k, 1]), "parked_pitch": float(robot.state(0.0).rpy[1])}
    record("sixtrack_resting_pitch", figures)
    for f in figures.values():
        assert f["plan_pitch"] == pytest.approx(f["parked_pitch"], abs=0.03)
    assert figures["3.2"]["plan_pitch"] < -0.15


def test_plan_slows_down_where_the_flippers_could_not_keep_up():
    """With ``flipper_use`` the planned end points never move over the body faster than that share of
    the flippers' rate limit allows (an end point turns about its flipper joint at ``T / 2``); with the
    whole limit they do at a short step, and only there is that plan faster."""
    terrain = Terrain((block(4.0, 0.0, 1.2, 3.0, 0.3),), (-2.0, 12.0, -3.0, 3.0))
    way = np.array([[0.0, 0.0], [10.0, 0.0]])
    fast = Plan(P, terrain.height_map(), way, PlanConfig(flipper_use=1.0))
    held = Plan(P, terrain.height_map(), way, PlanConfig(flipper_use=0.5))
    reach = P.flipper_rate_max * P.T / 2  # end point speed over the body at the full flipper rate

    def share(plan: Plan) -> np.ndarray:
        """Per sample, the share of the flippers' rate the plan asks for (finite differences)."""
        body = []
        for k in range(len(plan.s)):  # end points in the body frame: R(heading, pitch, roll)^T (p - com)
            rot = Rotation.from_euler("ZYX", [plan.heading[k], plan.tilt[k, 1], plan.tilt[k, 0]]).as_matrix()
            body.append((plan.ends[k] - plan.com[k]) @ rot)
        speed = np.linalg.norm(np.diff(np.array(body), axis=0), axis=2) / np.diff(plan.t)[:, None]
        return np.max(speed, axis=1) / reach

    record("sixtrack_pace_flippers", {"fast": float(np.max(share(fast))), "held": float(np.max(share(held)))})
    assert 0.6 < np.max(share(fast)) < 1.1
    assert np.max(share(held)) < 0.55
    assert held.duration > fast.duration
    far = (held.xy[:, 0] < 0.5) | (held.xy[:, 0] > 7.5)  # flat and away from the step
    far[:30] = far[-30:] = False
    np.testing.assert_allclose(held.v[far], fast.v[far], rtol=1e-3)


def test_feed_forward_leaves_the_bodys_planned_roll_and_pitch_to_the_terrain():
    """``Plan.at``'s ``pd_s`` is the end points' planned motion per metre of route less the share the
    body's planned roll and pitch give them (the controller's inputs do not tip the body); yaw stays in,
    as the belts turn the body. Checked against an independent computation of the body's rotation rate
    (scipy)."""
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
    dt = np.diff(plan.s)  # per metre of route
    omega = (rot[1:] * rot[:-1].inv()).as_rotvec() / dt[:, None]  # world frame
    z_b = rot[:-1].as_matrix()[:, :, 2]
    tip = omega - np.sum(omega * z_b, axis=1, keepdims=True) * z_b
    mid = 0.5 * (plan.ends[1:] + plan.ends[:-1]) - 0.5 * (plan.com[1:] + plan.com[:-1])[:, None, :]
    planned = np.diff(plan.ends, axis=0) / dt[:, None, None]
    expected = planned - np.cross(tip[:, None, :], mid)
    got = np.array([plan.at(0.5 * (a + b))[1].reshape(6, 3) for a, b in zip(plan.s[:-1], plan.s[1:], strict=True)])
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
    assert np.all(plan.at(plan.length + 1.0)[1] == 0.0) and plan.at(plan.length + 1.0)[3] == 0.0


def test_the_simulated_machine_has_the_models_limits():
    act = Actuation.for_model(P)
    assert (act.track_speed_max, act.flipper_rate_max) == (P.v_track_max, P.flipper_rate_max)
