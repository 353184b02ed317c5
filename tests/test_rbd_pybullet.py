"""Floating-base dynamics and frame Jacobians from a URDF against PyBullet (btInverseDynamics), 200 random states.

PyBullet's floating-base conventions (pybullet 3.2.7: ``PhysicsServerCommandProcessor.cpp`` and
btInverseDynamics' ``MultiBodyTreeImpl.cpp``, ``btMultiBodyTreeCreator.cpp``; each confirmed below):

* its base frame is the base link's inertial frame C: origin at the base CoM, axes the principal axes it
  picks (``getDynamicsInfo(body, -1)[3:5]`` is C's position ``p`` and rotation ``R`` in the URDF base frame;
  for non-diagonal URDF inertias it diagonalises iteratively, to ~3e-9 relative on a1's links, which leaves
  ~1e-11 in a1's comparisons);
* ``calculateMassMatrix`` and ``calculateJacobian`` take joint positions only: the base sits at the origin,
  unrotated; the base DOFs are [angular, linear] in C's axes, the linear one the velocity of C's origin.
  With ``nu = T v``, ``T = [[0, R^T], [R^T, -R^T [p]x]]`` on the base block and the joint permutation on the
  rest: ``M_ours = T^T M_pb T`` and ``J_ours = diag(R_C, R_C) J_pb T`` (``R_C`` C's world rotation).
  ``calculateJacobian``'s ``localPosition`` is from C for the base, but for other links from the link
  frame origin (the joint pivot), not from the link's CoM, in the link's inertial-frame axes;
* ``calculateInverseDynamics`` takes ``qdot``/``qddot`` in that [angular, linear] order (it does not swap
  them) but returns [force, moment] (it does), in C's axes, the moment about C's origin. The linear
  acceleration it takes is the classical acceleration of C's origin in C's axes,
  ``T a + [0; w_C x v_C]`` (``T`` is constant, but the coordinates are body-fixed): ``tau_ours = T^T tau_pb``;
* it turns the base quaternion into ZYX Euler angles but then builds the base rotation as
  ``Rx(roll) Ry(pitch) Rz(yaw)`` rather than ``Rz(yaw) Ry(pitch) Rx(roll)``, so with a general base
  orientation its gravity is wrong. The comparisons therefore pass the identity orientation and turn
  gravity into C's axes instead (exact: the base orientation enters the dynamics only through gravity),
  and ``test_pybullet_inverse_dynamics_rotates_the_base_as_rx_ry_rz`` pins the defect down.

Links without an ``<inertial>`` get 1 kg and unit inertia in PyBullet but are massless for us: they are
set to zero mass with ``changeDynamics`` before the first dynamics call (PyBullet builds its
inverse-dynamics tree on that first call).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pybullet as pb
import pybullet_data
import pytest

from models.common.rbd import GRAVITY, TreeDynamics
from models.common.urdf import parse
from models.common.urdf_tree import Inertial, Tree
from tests.conftest import record

DATA = Path(pybullet_data.getDataPath())
ROBOTS = {
    "biped": Path(__file__).resolve().parent.parent / "models" / "biped" / "model.urdf",
    "a1": DATA / "a1" / "a1.urdf",
    "laikago_toes": DATA / "laikago" / "laikago_toes.urdf",
}
#: Frames whose Jacobians are compared (the base link, fixed child links, moving links).
FRAMES = {
    "biped": ("pelvis", "torso", "l_sole_0", "r_foot"),
    "a1": ("trunk", "imu_link", "FR_toe", "RL_lower"),
    "laikago_toes": ("chassis", "FL_hip_motor", "RL_lower_leg", "toeFR"),
}
#: A fixed child frame (no rotation) also compared as a point on its moving parent link.
POINT_ON_PARENT = {"biped": "l_sole_0", "a1": "FR_toe", "laikago_toes": "toeFR"}
N_STATES = 200
TOL = 1e-9  # relative: max abs difference / max abs entry
G_WORLD = np.array([0.0, 0.0, -GRAVITY])
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _rel(actual: np.ndarray, expected: np.ndarray) -> float:
    """Max abs difference over the max abs entry of ``expected``."""
    return float(np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))


def _rot(quat) -> np.ndarray:
    """Rotation matrix of the unit quaternion (x, y, z, w); numpy, as PyBullet's ``multiplyTransforms`` and
    ``getQuaternionFromAxisAngle`` round to single precision."""
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _qmul(a, b) -> np.ndarray:
    """Quaternion product ``a b`` (x, y, z, w): the rotation ``R(a) R(b)``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _qconj(a) -> np.ndarray:
    return np.array([-a[0], -a[1], -a[2], a[3]])


def _qaxis(axis: int, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about coordinate axis ``axis``."""
    out = np.zeros(4)
    out[axis], out[3] = np.sin(angle / 2), np.cos(angle / 2)
    return out


@dataclass
class Robot:
    """A URDF loaded both ways: our CasADi functions, the PyBullet body and the map between them."""

    name: str
    client: int
    body: int
    fb: TreeDynamics
    perm: np.ndarray  # PyBullet DOF k (after the base) is our joint perm[k]
    base_p: np.ndarray  # PyBullet's base frame C in the URDF base frame: origin ...
    base_quat: np.ndarray  # ... and orientation (x, y, z, w)
    T: np.ndarray  # nu_pybullet = T v_ours (base block [angular, linear] of C, then joints)
    links: dict[str, int]  # link name -> PyBullet link index (the base is -1)
    mass: ca.Function
    bias: ca.Function
    frames: ca.Function  # q -> the Jacobian of every frame in FRAMES
    states: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (q, v, a)

    @property
    def base_r(self) -> np.ndarray:
        return _rot(self.base_quat)

    def joints(self, x: np.ndarray) -> list[float]:
        """The joint part of our ``q``/``v``/``a`` in PyBullet's DOF order."""
        return [float(val) for val in x[-self.fb.nj :][self.perm]]

    def pb_motion(self, v: np.ndarray, a: np.ndarray) -> tuple[list[float], list[float]]:
        """PyBullet's ``qdot`` and ``qddot`` for our ``(v, a)``: ``T v`` and ``T a + [0; w_C x v_C]``."""
        nu, acc = self.T @ v, self.T @ a
        acc[3:6] += np.cross(nu[0:3], nu[3:6])  # classical acceleration of C's origin
        return list(nu), list(acc)

    def from_pb_forces(self, tau_pb) -> np.ndarray:
        """Our ``tau`` from ``calculateInverseDynamics``' [force, moment, joints] (in C, about its origin)."""
        t = np.array(tau_pb)
        return self.T.T @ np.concatenate([t[3:6], t[0:3], t[6:]])

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """PyBullet's ``tau`` for our ``(q, v, a)``: identity base orientation, gravity turned into C's axes."""
        rot_c = _rot(q[3:7]) @ self.base_r
        pb.setGravity(*(rot_c.T @ G_WORLD), physicsClientId=self.client)
        qdot, qddot = self.pb_motion(v, a)
        tau = pb.calculateInverseDynamics(
            self.body, [0.0, 0.0, 0.0, *IDENTITY, *self.joints(q)], qdot, qddot, physicsClientId=self.client
        )
        pb.setGravity(*G_WORLD, physicsClientId=self.client)
        return self.from_pb_forces(tau)


def _base_map(fb: TreeDynamics, perm: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``T``: our v (base origin velocity and angular velocity in the base frame, joints) to PyBullet's."""
    t = np.zeros((fb.nv, fb.nv))
    t[0:3, 3:6] = r.T  # angular velocity in C's axes
    t[3:6, 0:3] = r.T  # velocity of C's origin: R^T (v + w x p)
    t[3:6, 3:6] = -r.T @ _skew(p)
    t[6 + np.arange(fb.nj), 6 + perm] = 1.0
    return t


def _load(name: str, client: int, tree: Tree | None = None) -> Robot:
    """Load ``ROBOTS[name]`` in PyBullet and build our functions once (``tree`` overrides the parsed one)."""
    path = ROBOTS[name]
    tree = tree or parse(path)
    fb = TreeDynamics(tree)
    body = pb.loadURDF(str(path), useFixedBase=False, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    links, uindex, limits = {tree.root: -1}, {}, {}
    for i in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, i, physicsClientId=client)
        link = info[12].decode()
        links[link] = i
        if tree.inertials[link].mass == 0.0:  # no <inertial>: PyBullet would make it 1 kg
            pb.changeDynamics(body, i, mass=0.0, localInertiaDiagonal=[0.0, 0.0, 0.0], physicsClientId=client)
        if info[3] >= 0:  # a DOF
            uindex[info[1].decode()] = info[4]
            limits[info[1].decode()] = (info[8], info[9])
    assert sorted(uindex) == sorted(fb.joint_names), (sorted(uindex), fb.joint_names)
    perm = np.array([fb.joint_names.index(j) for j in sorted(uindex, key=uindex.__getitem__)])
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    base_p, base_quat = np.array(info[3]), np.array(info[4])

    q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", fb.nv)
    outs = [fb.frame_jacobian(q, link) for link in FRAMES[name]]
    rng = np.random.default_rng(11)
    lo = np.array([limits[j][0] if limits[j][1] > limits[j][0] else -1.0 for j in fb.joint_names])
    hi = np.array([limits[j][1] if limits[j][1] > limits[j][0] else 1.0 for j in fb.joint_names])
    states = []
    for _ in range(N_STATES):
        quat = rng.normal(size=4)
        qq = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(lo, hi)])
        states.append((qq, rng.normal(size=fb.nv) * 2.0, rng.normal(size=fb.nv) * 2.0))
    return Robot(
        name=name,
        client=client,
        body=body,
        fb=fb,
        perm=perm,
        base_p=base_p,
        base_quat=base_quat,
        T=_base_map(fb, perm, base_p, _rot(base_quat)),
        links=links,
        mass=ca.Function("M", [q], [fb.mass_matrix(q)]),
        bias=ca.Function("b", [q, v], [fb.bias_forces(q, v)]),
        frames=ca.Function("frames", [q], outs),
        states=states,
    )


@pytest.fixture(scope="module")
def client():
    cid = pb.connect(pb.DIRECT)
    pb.setGravity(*G_WORLD, physicsClientId=cid)
    yield cid
    pb.disconnect(cid)


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request, client) -> Robot:
    return _load(request.param, client)


def test_mass_matrix_equals_pybullet(robot):
    """``M(q) = T^T M_pb T`` on every state (PyBullet ignores the base pose; so does our ``M``)."""
    worst = worst_joints = 0.0
    for q, _, _ in robot.states:
        m_ref = np.array(pb.calculateMassMatrix(robot.body, robot.joints(q), physicsClientId=robot.client))
        m_ours = np.array(robot.mass(q))
        worst = max(worst, _rel(m_ours, robot.T.T @ m_ref @ robot.T))
        worst_joints = max(worst_joints, _rel(m_ours[6:, 6:][np.ix_(robot.perm, robot.perm)], m_ref[6:, 6:]))
    record(f"rbd_mass_vs_pybullet_{robot.name}", {"states": N_STATES, "rel_err": worst, "joint_block": worst_joints})
    assert worst <= TOL, worst


def test_bias_forces_and_inverse_dynamics_equal_pybullet(robot):
    """``b(q, v)`` and ``M a + b`` against ``calculateInverseDynamics`` at ``(q, v, 0)`` and ``(q, v, a)``."""
    worst_b = worst_id = 0.0
    for q, v, a in robot.states:
        m, b = np.array(robot.mass(q)), np.array(robot.bias(q, v)).ravel()
        worst_b = max(worst_b, _rel(b, robot.inverse_dynamics(q, v, np.zeros_like(a))))
        worst_id = max(worst_id, _rel(m @ a + b, robot.inverse_dynamics(q, v, a)))
    record(f"rbd_bias_vs_pybullet_{robot.name}", {"states": N_STATES, "bias_rel_err": worst_b, "id_rel_err": worst_id})
    assert worst_b <= TOL and worst_id <= TOL, (worst_b, worst_id)


def test_frame_jacobians_equal_pybullet(robot):
    """World-aligned frame Jacobians against ``calculateJacobian``. Its ``localPosition`` is measured from C
    for the base, but for every other link from the link frame origin (the joint pivot, btInverseDynamics'
    body origin; not the link's CoM), in the link's inertial-frame axes. Compared: each frame's origin, and a
    fixed child frame as a point on its moving parent (which pins those axes down)."""
    fb, cid = robot.fb, robot.client
    child = POINT_ON_PARENT[robot.name]
    joint = next(j for j in fb.tree.joints if j.child == child)
    assert joint.kind == "fixed" and not np.any(joint.rpy), joint
    parent_inertial = pb.getDynamicsInfo(robot.body, robot.links[joint.parent], physicsClientId=cid)[4]
    on_parent = _rot(parent_inertial).T @ joint.xyz
    base_origin = -robot.base_r.T @ robot.base_p  # the base link origin seen from C
    zeros = [0.0] * fb.nj

    def pb_jacobian(q: np.ndarray, link: str, local: np.ndarray) -> np.ndarray:
        lin, ang = pb.calculateJacobian(
            robot.body, robot.links[link], list(local), robot.joints(q), zeros, zeros, physicsClientId=cid
        )
        world = np.kron(np.eye(2), _rot(q[3:7]) @ robot.base_r)
        return world @ np.vstack([np.array(lin), np.array(ang)]) @ robot.T

    worst_jac = worst_point = 0.0
    for q, _, _ in robot.states:
        out = robot.frames(q)
        for k, link in enumerate(FRAMES[robot.name]):
            jac = np.array(out[k])
            origin = base_origin if robot.links[link] < 0 else np.zeros(3)
            worst_jac = max(worst_jac, _rel(jac, pb_jacobian(q, link, origin)))
            if link == child:
                worst_point = max(worst_point, _rel(jac, pb_jacobian(q, joint.parent, on_parent)))
    record(
        f"rbd_jacobians_vs_pybullet_{robot.name}",
        {
            "states": N_STATES,
            "frames": list(FRAMES[robot.name]),
            "rel_err": worst_jac,
            f"{child}_as_point_on_{joint.parent}_rel_err": worst_point,
        },
    )
    assert worst_jac <= TOL and worst_point <= TOL, (worst_jac, worst_point)


def test_pybullet_inverse_dynamics_rotates_the_base_as_rx_ry_rz(robot):
    """Why the comparison above passes the identity base orientation: given a base quaternion, PyBullet's
    inverse dynamics equals ours at the base rotation ``Rx(roll) Ry(pitch) Rz(yaw)`` of that quaternion's
    ZYX angles, not at the quaternion's own rotation ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    worst_swapped = 0.0
    best_true = np.inf
    for q, v, a in robot.states[:20]:
        quat_c = _qmul(q[3:7], robot.base_quat)
        qdot, qddot = robot.pb_motion(v, a)
        tau = robot.from_pb_forces(
            pb.calculateInverseDynamics(
                robot.body, [0.0, 0.0, 0.0, *quat_c, *robot.joints(q)], qdot, qddot, physicsClientId=robot.client
            )
        )
        roll, pitch, yaw = pb.getEulerFromQuaternion(quat_c)
        swapped_c = _qmul(_qmul(_qaxis(0, roll), _qaxis(1, pitch)), _qaxis(2, yaw))  # Rx(roll) Ry(pitch) Rz(yaw)
        q_swapped = q.copy()
        q_swapped[3:7] = _qmul(swapped_c, _qconj(robot.base_quat))
        m = np.array(robot.mass(q))
        worst_swapped = max(worst_swapped, _rel(tau, m @ a + np.array(robot.bias(q_swapped, v)).ravel()))
        best_true = min(best_true, _rel(tau, m @ a + np.array(robot.bias(q, v)).ravel()))
    record(f"rbd_pybullet_euler_defect_{robot.name}", {"as_rx_ry_rz": worst_swapped, "as_quaternion_min": best_true})
    assert worst_swapped <= TOL, worst_swapped
    assert best_true > 1e-3, best_true


def test_the_comparison_detects_small_and_convention_errors(client):
    """The 1e-9 tolerance is tight: a 1e-6 relative change of one link's mass, swapping PyBullet's
    [angular, linear] base order, ignoring the base's inertial frame, or dropping ``w x v`` from the
    acceleration each moves the error far above it."""
    tree = parse(ROBOTS["a1"])
    heavier = dict(tree.inertials)
    ine = heavier["FR_upper"]
    heavier["FR_upper"] = Inertial(ine.mass * (1 + 1e-6), ine.com, ine.inertia)
    good = _load("a1", client)
    bad = _load("a1", client, dataclasses.replace(tree, inertials=heavier))
    swap = np.eye(good.fb.nv)[np.r_[3, 4, 5, 0, 1, 2, 6 : good.fb.nv]]
    naive = _base_map(good.fb, good.perm, np.zeros(3), np.eye(3))
    errors = {"mass_1e-6": 0.0, "swapped_base": 0.0, "no_inertial_frame": 0.0, "no_w_x_v": 0.0}
    for q, v, _ in good.states[:10]:
        m_ref = np.array(pb.calculateMassMatrix(good.body, good.joints(q), physicsClientId=client))
        errors["mass_1e-6"] = max(errors["mass_1e-6"], _rel(np.array(bad.mass(q)), good.T.T @ m_ref @ good.T))
        t = swap @ good.T
        errors["swapped_base"] = max(errors["swapped_base"], _rel(np.array(good.mass(q)), t.T @ m_ref @ t))
        errors["no_inertial_frame"] = max(
            errors["no_inertial_frame"], _rel(np.array(good.mass(q)), naive.T @ m_ref @ naive)
        )
        rot_c = _rot(q[3:7]) @ good.base_r
        pb.setGravity(*(rot_c.T @ G_WORLD), physicsClientId=client)
        tau = pb.calculateInverseDynamics(
            good.body,
            [0.0, 0.0, 0.0, *IDENTITY, *good.joints(q)],
            list(good.T @ v),
            [0.0] * good.fb.nv,
            physicsClientId=client,
        )
        pb.setGravity(*G_WORLD, physicsClientId=client)
        errors["no_w_x_v"] = max(errors["no_w_x_v"], _rel(np.array(good.bias(q, v)).ravel(), good.from_pb_forces(tau)))
    record("rbd_vs_pybullet_sensitivity_a1", errors)
    assert min(errors.values()) > 10 * TOL, errors
