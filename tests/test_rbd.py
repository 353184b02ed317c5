"""Floating-base dynamics from a URDF against Pinocchio (crba, rnea) on URDFs that ship in installed packages."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pybullet_data
import pytest

from bench.scaling import ROBOTS as SCALING
from bench.scaling import prepare
from models.common import spatial as sp
from models.common.linalg import rot_rpy_np
from models.common.rbd import TreeDynamics, fold_turn, quat_matrix
from models.common.urdf import URDFError, parse
from models.common.urdf_tree import Joint
from tests.conftest import record

pin = pytest.importorskip("pinocchio")

DATA = Path(pybullet_data.getDataPath())
ROBOTS = {
    "biped": Path(__file__).resolve().parent.parent / "models" / "biped" / "model.urdf",
    "a1": DATA / "a1" / "a1.urdf",
    "laikago": DATA / "laikago" / "laikago.urdf",
}
N_STATES = 200


def _pin_config(model, ours: tuple[str, ...], q: np.ndarray, v: np.ndarray):
    """Pinocchio's (q, v) and the permutation from our v to its v (it orders joints its own way)."""
    qp, vp, perm = [q[:7]], [v[:6]], []
    for i in range(2, model.njoints):
        k = ours.index(model.names[i])
        perm.append(k)
        angle = q[7 + k]
        qp.append([np.cos(angle), np.sin(angle)] if model.joints[i].nq == 2 else [angle])  # continuous: (cos, sin)
        vp.append([v[6 + k]])
    return np.concatenate(qp), np.concatenate(vp), np.concatenate([np.arange(6), 6 + np.array(perm)])


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_mass_matrix_and_bias_forces_equal_pinocchio(robot):
    fb = TreeDynamics(parse(ROBOTS[robot]))
    q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", fb.nv)
    mass = ca.Function("M", [q], [fb.mass_matrix(q)])
    bias = ca.Function("b", [q, v], [fb.bias_forces(q, v)])
    model = pin.buildModelFromUrdf(str(ROBOTS[robot]), pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(3)
    worst_m = worst_b = 0.0
    for _ in range(N_STATES):
        quat = rng.normal(size=4)
        qq = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, fb.nj)])
        vv = rng.normal(size=fb.nv) * 2.0
        qp, vp, perm = _pin_config(model, fb.joint_names, qq, vv)
        m_ref = pin.crba(model, data, qp)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        b_ref = pin.rnea(model, data, qp, vp, np.zeros(model.nv))
        m_ours = np.array(mass(qq))[np.ix_(perm, perm)]
        b_ours = np.array(bias(qq, vv)).ravel()[perm]
        worst_m = max(worst_m, float(np.max(np.abs(m_ours - m_ref)) / np.max(np.abs(m_ref))))
        worst_b = max(worst_b, float(np.max(np.abs(b_ours - b_ref)) / np.max(np.abs(b_ref))))
    record(f"rbd_vs_pinocchio_{robot}", {"states": N_STATES, "mass_matrix_rel_err": worst_m, "bias_rel_err": worst_b})
    assert worst_m <= 1e-9 and worst_b <= 1e-9, (worst_m, worst_b)


GOOD = """<robot name="r">
  <link name="base"><inertial><mass value="2"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="arm"><inertial><mass value="1"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint>
</robot>"""


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("revolute", "helical"), "joint 'j1': type 'helical'"),
        (('<parent link="base"/>', '<parent link="nowhere"/>'), "joint 'j1': parent link 'nowhere' does not exist"),
        (('<mass value="2"/>', '<mass value="two"/>'), "link 'base' inertial mass: 'two' is not a number"),
        (('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), "joint 'j1' axis: zero vector"),
        (
            ("</robot>", '<joint name="j2" type="fixed"><parent link="arm"/><child link="base"/></joint></robot>'),
            "root",
        ),
        (("robot", "robut"), "not <robot>"),
        (("</robot>", ""), "not well-formed"),
    ],
)
def test_malformed_urdfs_get_one_clear_error(edit, message):
    with pytest.raises(URDFError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse(GOOD.replace(*edit))


def test_a_good_urdf_parses():
    tree = parse(GOOD)
    assert tree.root == "base" and [j.name for j in tree.moving] == ["j1"]
    assert TreeDynamics(tree).nv == 7


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_frames_and_com_equal_pinocchio(robot):
    """Link frame poses, Jacobians (world-aligned), Jdot v and the CoM against Pinocchio; Jdot v also
    against the finite difference of J v along the motion."""
    tree = parse(ROBOTS[robot])
    fb = TreeDynamics(tree)
    links = [tree.links[-1], tree.links[len(tree.links) // 2]]
    q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", fb.nv)
    fns = {}
    for link in links:
        pos, rot = fb.frame_pose(q, link)
        _, jdv = fb.frame_motion(q, v, link)
        fns[link] = ca.Function("f", [q, v], [pos, rot, fb.frame_jacobian(q, link), jdv])
    com = ca.Function("c", [q], [fb.com(q)])
    model = pin.buildModelFromUrdf(str(ROBOTS[robot]), pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(5)
    worst = {"pose": 0.0, "jacobian": 0.0, "jdot_v": 0.0, "jdot_v_fd": 0.0, "com": 0.0}
    for _ in range(20):
        quat = rng.normal(size=4)
        qq = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, fb.nj)])
        vv = rng.normal(size=fb.nv)
        qp, vp, perm = _pin_config(model, fb.joint_names, qq, vv)
        pin.forwardKinematics(model, data, qp, vp, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, qp)
        worst["com"] = max(
            worst["com"], float(np.max(np.abs(np.array(com(qq)).ravel() - pin.centerOfMass(model, data, qp))))
        )
        for link in links:
            fid = model.getFrameId(link)
            pos, rot, jac, jdv = (np.array(x) for x in fns[link](qq, vv))
            ref = data.oMf[fid]
            worst["pose"] = max(
                worst["pose"],
                float(np.max(np.abs(pos.ravel() - ref.translation))),
                float(np.max(np.abs(rot - ref.rotation))),
            )
            j_ref = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            worst["jacobian"] = max(worst["jacobian"], float(np.max(np.abs(jac[:, perm] - j_ref))))
            a_lin = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            a_ang = pin.getFrameAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).angular
            worst["jdot_v"] = max(worst["jdot_v"], float(np.max(np.abs(jdv.ravel() - np.concatenate([a_lin, a_ang])))))
            # finite difference of J v along the motion (central, on the configuration manifold)
            h = 1e-6
            qp_plus, qp_minus = pin.integrate(model, qp, vp * h), pin.integrate(model, qp, -vp * h)
            jv = []
            for qx in (qp_plus, qp_minus):
                pin.computeJointJacobians(model, data, qx)
                pin.updateFramePlacements(model, data)
                jv.append(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED) @ vp)
            fd = (jv[0] - jv[1]) / (2 * h)
            worst["jdot_v_fd"] = max(
                worst["jdot_v_fd"], float(np.max(np.abs(jdv.ravel() - fd)) / max(1.0, np.max(np.abs(fd))))
            )
            pin.computeJointJacobians(model, data, qp)
            pin.updateFramePlacements(model, data)
    record(f"rbd_frames_vs_pinocchio_{robot}", worst)
    assert worst["pose"] < 1e-12 and worst["jacobian"] < 1e-12 and worst["jdot_v"] < 1e-10 and worst["com"] < 1e-12, (
        worst
    )
    assert worst["jdot_v_fd"] < 1e-6, worst


def _larger_robot(name: str, tmp_path: Path) -> Path:
    """A robot of the scaling table (example-robot-data), prepared as the bench prepares it."""
    robot = next(r for r in SCALING if r.name == name)
    source = robot.path()
    if source is None:
        pytest.skip(f"{robot.source} is not installed (pip install example-robot-data)")
    prepare(source, tmp_path / "model.urdf")
    return tmp_path / "model.urdf"


#: A small tree with every joint kind the dynamics handle: prismatic joints (one on a tilted axis),
#: a continuous joint, a revolute joint on a skew axis, a fixed link with mass, turned frames.
MIXED_URDF = """<robot name="mixed">
  <link name="base"><inertial><origin xyz="0.01 0.02 -0.03"/><mass value="4"/>
    <inertia ixx="0.05" ixy="0.001" ixz="0" iyy="0.06" iyz="0.002" izz="0.07"/></inertial></link>
  {links}
</robot>"""


def _mixed_urdf() -> str:
    joints = [
        ("a", "base", "prismatic", "1 0 0", "0.1 0 0", "0 0 0"),
        ("b", "a", "revolute", "0 0.6 0.8", "0 0.2 0.1", "0.3 -0.2 0.5"),
        ("c", "b", "continuous", "0 0 1", "0.2 0 0", "1.5707963267948966 0 0"),
        ("d", "base", "prismatic", "0.6 0 0.8", "-0.1 0.1 0", "0 0.4 0"),
        ("e", "d", "revolute", "0 1 0", "0 0 -0.2", "0 0 0"),
    ]
    parts = []
    for name, parent, kind, axis, xyz, rpy in joints:
        parts.append(
            f'<link name="{name}"><inertial><origin xyz="0.05 -0.01 0.02" rpy="0.1 0.2 0.3"/><mass value="1.2"/>'
            '<inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.012" iyz="0" izz="0.015"/></inertial></link>'
            f'<joint name="j{name}" type="{kind}"><parent link="{parent}"/><child link="{name}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            '<limit effort="10" velocity="1" lower="-1" upper="1"/></joint>'
        )
    parts.append(
        '<link name="tool"><inertial><mass value="0.3"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0"'
        ' izz="0.001"/></inertial></link><joint name="jtool" type="fixed"><parent link="c"/><child link="tool"/>'
        '<origin xyz="0 0.1 0" rpy="0 0 1.5707963267948966"/></joint>'
    )
    return MIXED_URDF.format(links="\n  ".join(parts))


def _integrate_first_order(q: ca.SX, dq: ca.SX) -> ca.SX:
    """``q (+) dq`` to first order in the tangent ``dq`` (base displacement and rotation in the base
    frame: Pinocchio's tangent space, in which the derivatives are taken)."""
    x, y, z, w = (q[3 + i] for i in range(4))
    d = dq[3:6] / 2
    quat = ca.vertcat(
        x + w * d[0] + y * d[2] - z * d[1],
        y + w * d[1] + z * d[0] - x * d[2],
        z + w * d[2] + x * d[1] - y * d[0],
        w - x * d[0] - y * d[1] - z * d[2],
    )
    return ca.vertcat(q[0:3] + ca.mtimes(quat_matrix(q[3:7]), dq[0:3]), quat, q[7:] + dq[6:])


@pytest.mark.parametrize("robot", ["biped", "mixed", "anymal_kinova", "g1"])
def test_dynamics_functions_equal_pinocchio(robot, tmp_path):
    """Inverse dynamics, forward dynamics (against aba) and the RNEA derivatives (against
    computeRNEADerivatives, dq in the tangent space, and against CasADi's Jacobian of the RNEA) on 200
    random states, within 1e-9 relative."""
    if robot == "mixed":
        path = tmp_path / "mixed.urdf"
        path.write_text(_mixed_urdf())
    else:
        path = ROBOTS["biped"] if robot == "biped" else _larger_robot(robot, tmp_path)
    fb = TreeDynamics(parse(path, allow_massless=True))
    q, v, a = ca.SX.sym("q", fb.nq), ca.SX.sym("v", fb.nv), ca.SX.sym("a", fb.nv)
    inv = ca.Function("id", [q, v, a], [fb.rnea(q, v, a)])
    fwd = ca.Function("fd", [q, v, a], [fb.forward_dynamics(q, v, a)])
    der = ca.Function("der", [q, v, a], list(fb.rnea_derivatives(q, v, a)))
    # a second reference: CasADi's Jacobian of the RNEA itself at q (+) dq, dq = 0
    dq = ca.SX.sym("dq", fb.nv)
    tau = fb.rnea(_integrate_first_order(q, dq), v, a)
    both = ca.substitute(ca.jacobian(tau, ca.vertcat(dq, v)), dq, ca.DM.zeros(fb.nv))
    ad = ca.Function("ad", [q, v, a], [both[:, : fb.nv], both[:, fb.nv :]])
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(11)
    worst = {"inverse_dynamics": 0.0, "forward_dynamics": 0.0, "dtau_dq": 0.0, "dtau_dv": 0.0, "vs_jacobian": 0.0}

    def rel(ours: np.ndarray, ref: np.ndarray) -> float:
        return float(np.max(np.abs(ours - ref)) / np.max(np.abs(ref)))

    for _ in range(N_STATES):
        quat = rng.normal(size=4)
        qq = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, fb.nj)])
        vv, aa, tt = rng.normal(size=fb.nv), rng.normal(size=fb.nv), rng.normal(size=fb.nv) * 10
        qp, vp, perm = _pin_config(model, fb.joint_names, qq, vv)
        ap, tp = aa[perm], tt[perm]
        worst["inverse_dynamics"] = max(
            worst["inverse_dynamics"], rel(np.array(inv(qq, vv, aa)).ravel()[perm], pin.rnea(model, data, qp, vp, ap))
        )
        worst["forward_dynamics"] = max(
            worst["forward_dynamics"], rel(np.array(fwd(qq, vv, tt)).ravel()[perm], pin.aba(model, data, qp, vp, tp))
        )
        pin.computeRNEADerivatives(model, data, qp, vp, ap)
        d_q, d_v = (np.array(x)[np.ix_(perm, perm)] for x in der(qq, vv, aa))
        worst["dtau_dq"] = max(worst["dtau_dq"], rel(d_q, data.dtau_dq))
        worst["dtau_dv"] = max(worst["dtau_dv"], rel(d_v, data.dtau_dv))
        for ours, ref in zip(der(qq, vv, aa), ad(qq, vv, aa), strict=True):
            worst["vs_jacobian"] = max(worst["vs_jacobian"], rel(np.array(ours), np.array(ref)))
    record(f"dynamics_vs_pinocchio_{robot}", {"states": N_STATES, "nv": fb.nv, "max_rel_err": worst})
    assert max(worst.values()) <= 1e-9, worst


def test_the_rotation_of_a_quaternion_is_that_of_its_unit_multiple():
    """quat_matrix takes no square root: on any non-zero quaternion (scaled from 1e-3 to 1e3) it equals
    Pinocchio's rotation of the normalised one, and it is orthonormal with determinant 1."""
    quat = ca.SX.sym("quat", 4)
    rot = ca.Function("rot", [quat], [quat_matrix(quat)])
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        x = rng.normal(size=4)
        unit = x / np.linalg.norm(x)
        ref = pin.Quaternion(unit[3], *unit[:3]).toRotationMatrix()  # (w, x, y, z)
        for scale in (1e-3, 1.0, 1e3):
            r = np.array(rot(scale * x))
            worst = max(worst, np.abs(r - ref).max(), np.abs(r @ r.T - np.eye(3)).max())
            assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    assert worst < 1e-13, worst
    assert not np.isfinite(np.array(rot(np.zeros(4)))).all()  # no rotation: not a silent identity


def _six(a) -> np.ndarray:
    big_a, big_b, big_c = (np.array(ca.DM(x)) for x in a)
    return np.block([[big_a, big_b], [big_b.T, big_c]])


@pytest.mark.parametrize("axis", [((0, 0, 1), (0, 0, 0)), ((0, 0, 0), (0, -1, 0)), ((0.6, 0.8, 0), (0, 0, 0))])
def test_an_articulated_inertia_loses_exactly_what_its_joint_projects_out(axis) -> None:
    """``(IA - U U^T / D) S = 0``: :func:`spatial.without_axis` writes those entries as zeros for an
    axis-aligned ``S`` (the rest unchanged), and leaves any other subspace alone."""
    rng = np.random.default_rng(3)
    root = rng.normal(size=(3, 3))
    art = sp.articulated((ca.DM(2.0 + rng.random()), ca.DM(rng.normal(size=3)), ca.DM(root @ root.T + 3 * np.eye(3))))
    s = (ca.DM(axis[0]), ca.DM(axis[1]))
    big_u = sp.articulated_times(art, s)
    full = sp.outer_update(art, big_u, 1 / sp.pair(s, big_u))
    cut = sp.without_axis(full, s)
    s6 = np.concatenate([np.ravel(np.array(ca.DM(x))) for x in s])
    np.testing.assert_allclose(_six(full) @ s6, 0.0, atol=1e-12)  # the identity the cut rests on
    if np.count_nonzero(s6) > 1:
        assert cut is full
        return
    k = int(np.flatnonzero(s6)[0])
    assert np.all(_six(cut)[k, :] == 0) and np.all(_six(cut)[:, k] == 0)
    assert np.count_nonzero(_six(full)[k, :] == 0) < 6  # computed, not zero, before the cut
    keep = np.arange(6) != k
    np.testing.assert_array_equal(_six(cut)[np.ix_(keep, keep)], _six(full)[np.ix_(keep, keep)])


def test_a_body_force_about_the_centre_of_mass_equals_the_origin_form() -> None:
    """:func:`spatial.body_force` (about the centre of mass, ``v x m v`` left out) is ``I a + v x* I v``
    written about the origin, with and without an acceleration."""
    rng = np.random.default_rng(11)
    root = rng.normal(size=(3, 3))
    inertia = (ca.DM(3.2), ca.DM(3.2 * rng.normal(size=3)), ca.DM(root @ root.T + np.eye(3)))
    vel = (ca.DM(rng.normal(size=3)), ca.DM(rng.normal(size=3)))
    acc = (ca.DM(rng.normal(size=3)), ca.DM(rng.normal(size=3)))
    for a in (acc, None):
        want = sp.cross_force(vel, sp.inertia_times(inertia, vel), None if a is None else sp.inertia_times(inertia, a))
        got = sp.body_force(inertia, vel, a)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(np.array(ca.DM(g)), np.array(ca.DM(w)), rtol=1e-12, atol=1e-12)


def test_a_massless_rotor_feels_only_its_spin() -> None:
    """A body without mass (a rotor: inertia, no mass, no first moment) has no centre of mass: its force
    is ``(I alpha + w x I w, 0)``, written out here, not taken from the origin form it falls back to."""
    rng = np.random.default_rng(12)
    root = rng.normal(size=(3, 3))
    i_o = root @ root.T + np.eye(3)
    w, v, alpha, a = (rng.normal(size=3) for _ in range(4))
    n, f = sp.body_force((ca.DM(0.0), ca.DM.zeros(3), ca.DM(i_o)), (ca.DM(w), ca.DM(v)), (ca.DM(alpha), ca.DM(a)))
    np.testing.assert_allclose(np.ravel(np.array(ca.DM(n))), i_o @ alpha + np.cross(w, i_o @ w), rtol=1e-12)
    np.testing.assert_array_equal(np.ravel(np.array(ca.DM(f))), np.zeros(3))


@pytest.mark.parametrize(
    ("kind", "rpy", "axis", "folded"),
    [
        ("revolute", (0.0, 0.1749, 0.0), (0, 1, 0), 0.1749),  # g1's knee: turned about its own axis
        ("continuous", (-0.2792, 0.0, 0.0), (-1, 0, 0), 0.2792),  # about the axis, the other way
        ("revolute", (0.2792, 0.0, 0.0), (0, 1, 0), None),  # about another axis
        ("revolute", (0.0, np.pi / 2, 0.0), (0, 1, 0), None),  # a quarter turn: already free
        ("prismatic", (0.0, 0.3, 0.0), (0, 1, 0), None),
    ],
)
def test_a_turn_about_the_joints_own_axis_folds_into_its_angle(kind, rpy, axis, folded) -> None:
    """:func:`rbd.fold_turn`: ``R J(q) = J(q + angle)`` when ``R`` turns about the joint's axis only."""
    joint = Joint("j", kind, "a", "b", np.zeros(3), np.array(rpy), np.array(axis, dtype=float))
    rot = sp.snap(rot_rpy_np(np.array(rpy)))
    out, angle = fold_turn(rot, joint)
    if folded is None:
        assert angle == 0.0 and out is rot
        return
    assert angle == pytest.approx(folded, abs=1e-15) and np.array_equal(out, np.eye(3))
    q = 0.37
    turn = sp.axis_rotation(joint.axis, ca.DM(np.cos(q)), ca.DM(np.sin(q)))
    both = sp.axis_rotation(joint.axis, ca.DM(np.cos(q + angle)), ca.DM(np.sin(q + angle)))
    np.testing.assert_allclose(np.array(ca.evalf(ca.mtimes(ca.DM(rot), turn))), np.array(ca.evalf(both)), atol=1e-15)
