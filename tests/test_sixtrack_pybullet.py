"""The rendered six-track URDF, loaded in PyBullet, reproduces the CasADi kinematics.

The base is fixed at the world origin with identity orientation, so PyBullet's
world frame is the model's body frame.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pybullet as pb
import pytest

from codegen.registry import load_model
from models.sixtrack.params import N_LEGS, PARAMS_FILE, ParamError, load_params
from sim.sixtrack.urdf import render_urdf, write_urdf

POS_TOL = 1e-9  # [m]
JAC_TOL = 1e-9  # [m/rad]
F32_POS_TOL = 1e-6  # [m] for PyBullet outputs computed in single precision
N_FK = 200
N_JAC = 50


def assert_close(actual: np.ndarray, expected: np.ndarray, atol: float, what: str) -> float:
    """Assert ``|actual - expected| <= atol`` elementwise; report the worst entry.

    Args:
        actual: Measured values.
        expected: Reference values, same shape.
        atol: Absolute tolerance.
        what: Description used in the failure message.

    Returns:
        The maximal absolute error.
    """
    a = np.asarray(actual, dtype=float)
    b = np.asarray(expected, dtype=float)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    err = np.abs(a - b)
    worst = float(err.max()) if err.size else 0.0
    if not worst <= atol:
        idx = np.unravel_index(int(np.argmax(err)), err.shape)
        raise AssertionError(
            f"{what}: max error {worst:.3e} > {atol:.1e} at index {tuple(int(k) for k in idx)} "
            f"(actual {a[idx]!r}, expected {b[idx]!r})"
        )
    return worst


@dataclass(frozen=True)
class Robot:
    """A loaded PyBullet robot and its joint/link lookup tables."""

    client: int
    body: int
    joints: dict[str, int]  # joint name -> joint index
    links: dict[str, int]  # child link name -> link index (== joint index)
    dof_columns: dict[str, int]  # movable joint name -> column in calculateJacobian
    n_dof: int

    def set_theta(self, theta: np.ndarray) -> None:
        """Reset all joints to ``theta = [th11, th12, ..., th61, th62]``."""
        for i in range(N_LEGS):
            for k, name in enumerate(("cantilever_joint", "flipper_joint")):
                pb.resetJointState(
                    self.body, self.joints[f"{name}_{i + 1}"], float(theta[2 * i + k]), physicsClientId=self.client
                )

    def dof_vector(self, theta: np.ndarray) -> list[float]:
        """``theta`` reordered into PyBullet's movable-DoF order."""
        q = [0.0] * self.n_dof
        for i in range(N_LEGS):
            q[self.dof_columns[f"cantilever_joint_{i + 1}"]] = float(theta[2 * i])
            q[self.dof_columns[f"flipper_joint_{i + 1}"]] = float(theta[2 * i + 1])
        return q


@pytest.fixture(scope="module")
def robot(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Robot]:
    """PyBullet (DIRECT) with the rendered URDF loaded on a fixed base at the origin."""
    path = write_urdf(tmp_path_factory.mktemp("urdf") / "sixtrack.urdf")
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(
            str(path),
            basePosition=[0, 0, 0],
            baseOrientation=[0, 0, 0, 1],
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        joints: dict[str, int] = {}
        links: dict[str, int] = {}
        dof_columns: dict[str, int] = {}
        for j in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, j, physicsClientId=client)
            name, jtype, link = info[1].decode(), info[2], info[12].decode()
            joints[name] = j
            links[link] = j
            if jtype != pb.JOINT_FIXED:
                dof_columns[name] = len(dof_columns)
        yield Robot(client, body, joints, links, dof_columns, len(dof_columns))
    finally:
        pb.disconnect(client)


@pytest.fixture(scope="module")
def funcs() -> dict[str, ca.Function]:
    """The model's ``end_points_body`` and ``leg_jacobians`` CasADi functions."""
    model = load_model("sixtrack")
    return {name: model.function(name) for name in ("end_points_body", "leg_jacobians")}


def _random_thetas(seed: int, n: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(n, 2 * N_LEGS))


def test_urdf_loads_with_twelve_revolute_joints(robot: Robot) -> None:
    """PyBullet sees exactly the 12 named revolute joints (about +y) and the six end links."""
    revolute = {}
    for name, j in robot.joints.items():
        info = pb.getJointInfo(robot.body, j, physicsClientId=robot.client)
        if info[2] == pb.JOINT_REVOLUTE:
            revolute[name] = tuple(info[13])
    expected = {f"{kind}_{i}" for i in range(1, N_LEGS + 1) for kind in ("cantilever_joint", "flipper_joint")}
    assert set(revolute) == expected
    assert robot.n_dof == 2 * N_LEGS
    for name, axis in revolute.items():
        assert axis == pytest.approx((0.0, 1.0, 0.0)), name
    for i in range(1, N_LEGS + 1):
        assert f"end_{i}" in robot.links


def test_urdf_inertias_are_physical() -> None:
    """Every link has positive mass and a positive definite inertia obeying the triangle inequality."""
    root = ET.fromstring(render_urdf())
    links = root.findall("link")
    assert len(links) == 1 + 3 * N_LEGS
    for link in links:
        inertial = link.find("inertial")
        assert inertial is not None, link.get("name")
        mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
        assert mass_el is not None and inertia_el is not None, link.get("name")
        assert float(mass_el.get("value", "nan")) > 0, link.get("name")
        g = {k: float(inertia_el.get(k, "nan")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        mat = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
        eig = np.linalg.eigvalsh(mat)
        assert eig.min() > 0, link.get("name")
        a, b, c = sorted(eig)
        assert a + b >= c * (1 - 1e-12), link.get("name")


def test_end_points_match_casadi(robot: Robot, funcs: dict[str, ca.Function]) -> None:
    """URDF forward kinematics of each ``end_i`` link frame equals ``end_points_body``.

    ``getLinkState`` index 4 (worldLinkFramePosition, the URDF link frame) is
    computed client-side in single precision by this PyBullet build (errors of
    ~3e-8 m), while index 0 (the COM frame) is double precision. The end links
    have a zero inertial origin (checked via index 2), so index 0 *is* the link
    frame: it is compared at 1e-9 m and index 4 is cross-checked at float32 level.
    """
    worst = 0.0
    worst_f32 = 0.0
    for n, theta in enumerate(_random_thetas(1, N_FK)):
        robot.set_theta(theta)
        ref = np.asarray(funcs["end_points_body"](theta)).reshape(N_LEGS, 3)
        states = [
            pb.getLinkState(
                robot.body,
                robot.links[f"end_{i + 1}"],
                computeForwardKinematics=True,
                physicsClientId=robot.client,
            )
            for i in range(N_LEGS)
        ]
        com = np.array([s[0] for s in states])
        local_inertial = np.array([s[2] for s in states])
        link_frame = np.array([s[4] for s in states])
        assert_close(local_inertial, np.zeros((N_LEGS, 3)), 0.0, f"end-link inertial offsets, sample {n}")
        worst = max(worst, assert_close(com, ref, POS_TOL, f"end points, sample {n}, theta={theta.tolist()}"))
        worst_f32 = max(worst_f32, assert_close(link_frame, ref, F32_POS_TOL, f"end link frames (f32), sample {n}"))
    print(f"max end-point error: {worst:.3e} m (link-frame index 4, single precision: {worst_f32:.3e} m)")


def test_leg_jacobians_match_pybullet(robot: Robot, funcs: dict[str, ca.Function]) -> None:
    """PyBullet's translational Jacobian of ``end_i`` w.r.t. leg i's two joints equals ``leg_jacobians``."""
    zeros = [0.0] * robot.n_dof
    worst = 0.0
    for n, theta in enumerate(_random_thetas(2, N_JAC)):
        robot.set_theta(theta)
        ref = np.asarray(funcs["leg_jacobians"](theta))
        assert ref.shape == (3 * N_LEGS, 2)
        q = robot.dof_vector(theta)
        for i in range(N_LEGS):
            # localPosition is relative to the link's COM frame; the end links' inertial origin is the link origin.
            lin, _ang = pb.calculateJacobian(
                robot.body,
                robot.links[f"end_{i + 1}"],
                [0.0, 0.0, 0.0],
                q,
                zeros,
                zeros,
                physicsClientId=robot.client,
            )
            lin = np.asarray(lin)
            assert lin.shape == (3, robot.n_dof)
            cols = [robot.dof_columns[f"cantilever_joint_{i + 1}"], robot.dof_columns[f"flipper_joint_{i + 1}"]]
            others = [c for c in range(robot.n_dof) if c not in cols]
            worst = max(
                worst, assert_close(lin[:, cols], ref[3 * i : 3 * i + 3, :], JAC_TOL, f"J leg {i + 1}, sample {n}")
            )
            assert_close(lin[:, others], np.zeros((3, len(others))), JAC_TOL, f"J leg {i + 1} other legs, sample {n}")
    print(f"max leg-Jacobian error: {worst:.3e} m/rad")


@pytest.mark.parametrize(
    ("pattern", "replacement", "match"),
    [
        (r"^T_m\s*=\s*[-0-9.eE+]+", "T_m = -0.9", "T_m"),
        (r"^L_m\s*=\s*[-0-9.eE+]+", 'L_m = "long"', "L_m"),
        (r"^leg3_m\s*=.*$", "leg3_m = [0.00, 0.40, -0.05]", "leg3_m"),
        (r"^body_size_m\s*=.*$", "body_size_m = [1.6, 0.8]", "body_size_m"),
    ],
)
def test_invalid_params_raise(tmp_path: Path, pattern: str, replacement: str, match: str) -> None:
    """A modified copy of ``params.toml`` with one bad value raises ``ParamError`` naming the key."""
    text, count = re.subn(pattern, replacement, PARAMS_FILE.read_text(), count=1, flags=re.MULTILINE)
    assert count == 1, f"pattern {pattern!r} not found in params.toml"
    bad = tmp_path / "params.toml"
    bad.write_text(text)
    with pytest.raises(ParamError, match=match):
        load_params(bad)


def test_unmodified_params_copy_loads(tmp_path: Path) -> None:
    """Control: the verbatim copy loads and renders, so the failures above come from the edits."""
    good = tmp_path / "params.toml"
    good.write_text(PARAMS_FILE.read_text())
    assert render_urdf(load_params(good)) == render_urdf()
