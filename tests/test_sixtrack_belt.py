"""The six-track belt physics in PyBullet: still, straight, turning, the friction cone, numpy and C bit for bit."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from models.sixtrack.params import load_params
from sim.sixtrack import run as runner
from sim.sixtrack.pose import centre_tilted_theta, drive_theta
from sim.sixtrack.robot import Actuation, SixTrackSim
from sim.terrain import Terrain, block
from sim.world import World
from tests.conftest import record

P = load_params()


def _robot(terrain: Terrain, dt: float = 1.0 / runner.PHYSICS_HZ):
    world = World(terrain, dt)
    robot = SixTrackSim(world.client, P, (0.0, 0.0, 0.33), 0.0, drive_theta(P))
    for _ in range(250):
        robot.pre_step(dt)
        world.step()
    return world, robot


def drive_for(world: World, robot: SixTrackSim, vr: float, vl: float, seconds: float) -> None:
    robot.command(vr, vl, np.zeros(6))
    for _ in range(int(seconds / world.dt)):
        robot.pre_step(world.dt)
        world.step()


def test_belt_model_holds_still_drives_straight_and_skids_in_turns():
    world, robot = _robot(Terrain((), (-5, 25, -10, 10)))
    with world:
        s0 = robot.state(0.0)
        drive_for(world, robot, 0.0, 0.0, 2.0)
        s1 = robot.state(2.0)
        creep = float(np.linalg.norm(s1.pos[:2] - s0.pos[:2]))
        assert creep < 2e-3, f"the parked robot crept {creep:.4f} m in 2 s"
        # parked, the ground carries the whole weight; in the drive pose the tilted front and rear
        # tracks reach lower than the flat centre ones, so the machine stands on those four
        weight = robot.weight
        assert float(np.sum(s1.load)) == pytest.approx(weight, rel=0.01)
        assert float(np.sum(s1.load[2:4])) < 0.05 * weight
        assert min(s1.load[[0, 1, 4, 5]]) > 0.15 * weight
        drive_for(world, robot, 0.5, 0.5, 4.0)
        s2 = robot.state(6.0)
        assert s2.vel[0] == pytest.approx(0.5, abs=0.02)  # no slip when driving straight on flat ground
        drive_for(world, robot, 0.6, 0.2, 4.0)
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
            drive_for(world, robot, 0.0, 0.0, 1.0)
            parked = robot.state(1.0)
            drive_for(world, robot, 0.6, 0.2, 4.0)
            slip, yaw_rate = [], []
            for _ in range(100):  # two seconds of the turn
                drive_for(world, robot, 0.6, 0.2, 0.02)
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
        drive_for(world, robot, 0.3, 0.3, 4.0)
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
