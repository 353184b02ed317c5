"""Fixed bases and mimic joints against Pinocchio, on the robots people bring (example-robot-data).

Pinocchio 4.1 models a mimic joint (``buildModelFromUrdf(..., mimic=True)``) in its mass matrix and
RNEA, but its ABA and RNEA derivatives refuse one. The reference is therefore Pinocchio's model with
every joint free, folded by the mimic rules (``G^T M G``, ``G^T tau(q(G q), G v, G a)``, ``M_red^-1
(tau - b_red)``, ``G^T dtau G``), which its mimic model reproduces where it has the algorithm (checked
here too). Mass matrix, bias forces, RNEA, ABA and the RNEA derivatives within 1e-9 relative on 200
states (ABA: see ``ROUNDING``).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from bench import pinocchio as pb
from models.common.rbd import TreeDynamics
from models.common.urdf import parse
from tests.conftest import record
from tests.test_rbd import _mixed_urdf

pin = pytest.importorskip("pinocchio")

N_STATES = 200
TOL = 1e-9
#: A backward-stable solve's forward error is about ``cond(M)`` times this: the ABA comparison's
#: tolerance is ``max(TOL, cond(M) * ROUNDING)``, i.e. TOL itself up to cond(M) = 1e7.
ROUNDING = 1e-16
#: (file under example-robot-data's robots/, its base, whether ``--base`` must say it: Panda's root has
#: mass, as an arm's may; the others' base is read off their root).
ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf", "fixed", True),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "fixed", False),
    "talos": ("talos_data/robots/talos_full_v2.urdf", "floating", False),
    "go1": ("go1_description/urdf/go1.urdf", "floating", False),
    "icub": ("icub_description/robots/icub.urdf", "floating", False),
}


def erd(relative: str) -> Path:
    for prefix in pb.prefixes():
        path = prefix / "share" / "example-robot-data" / "robots" / relative
        if path.is_file():
            return path
    pytest.skip(f"example-robot-data's {relative} is not installed (pip install example-robot-data)")


class Reference:
    """Pinocchio's free model of a URDF and the map from our coordinates to its."""

    def __init__(self, path: Path, dyn: TreeDynamics) -> None:
        root = (pin.JointModelFreeFlyer(),) if dyn.floating else ()
        self.model = pin.buildModelFromUrdf(str(path), *root)
        self.data = self.model.createData()
        self.dyn = dyn
        nb = dyn.base_nv
        by_name = {j.name: j for j in dyn.tree.moving}
        self.fold = np.zeros((self.model.nv, dyn.nv))  # Pinocchio's v = fold @ ours
        self.fold[:nb, :nb] = np.eye(nb)
        first = 2 if dyn.floating else 1
        self.joints = []
        for i in range(first, self.model.njoints):
            joint, j = self.model.joints[i], by_name[self.model.names[i]]
            src = j.mimic.joint if j.mimic else j.name
            mult, off = (j.mimic.multiplier, j.mimic.offset) if j.mimic else (1.0, 0.0)
            self.fold[joint.idx_v, nb + dyn.joint_names.index(src)] = mult
            self.joints.append((joint, dyn.base_nq + dyn.joint_names.index(src), mult, off))
        assert len(self.joints) == len(dyn.tree.moving)

    def q(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        out[: self.dyn.base_nq] = q[: self.dyn.base_nq]
        for joint, k, mult, off in self.joints:
            x = mult * q[k] + off
            out[joint.idx_q : joint.idx_q + joint.nq] = [np.cos(x), np.sin(x)] if joint.nq == 2 else [x]
        return out


def _states(dyn: TreeDynamics, rng: np.random.Generator):
    for _ in range(N_STATES):
        joints = rng.uniform(-np.pi, np.pi, dyn.nj)
        if dyn.floating:
            quat = rng.normal(size=4)
            q = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), joints])
        else:
            q = joints
        yield q, rng.normal(size=dyn.nv), rng.normal(size=dyn.nv), rng.normal(size=dyn.nv) * 10


def _functions(dyn: TreeDynamics) -> dict[str, ca.Function]:
    q, v, a = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv), ca.SX.sym("a", dyn.nv)
    d_q, d_v = dyn.rnea_derivatives(q, v, a)
    return {
        "mass_matrix": ca.Function("M", [q], [dyn.mass_matrix(q)]),
        "bias_forces": ca.Function("b", [q, v], [dyn.bias_forces(q, v)]),
        "inverse_dynamics": ca.Function("id", [q, v, a], [dyn.rnea(q, v, a)]),
        "forward_dynamics": ca.Function("fd", [q, v, a], [dyn.forward_dynamics(q, v, a)]),
        "rnea_derivatives": ca.Function("der", [q, v, a], [d_q, d_v]),
    }


def _backward(m: np.ndarray, b: np.ndarray, tau: np.ndarray, a: np.ndarray) -> float:
    """How far ``a`` is from solving ``M a + b = tau``, relative to the sizes involved (normwise)."""
    scale = np.linalg.norm(m, 2) * np.linalg.norm(a) + np.linalg.norm(b) + np.linalg.norm(tau)
    return float(np.linalg.norm(m @ a + b - tau) / scale)


def _rel(ours: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(ours - ref)) / max(np.max(np.abs(ref)), 1e-300))


def mixed_mimic(folder: Path) -> Path:
    """A floating base with a mimic joint that follows a joint before an independent one (every joint
    kind: ``tests/test_rbd.py``'s mixed tree, its joint e made to follow joint b), which no public robot
    here has."""
    text = _mixed_urdf()
    at = text.index("</joint>", text.index('<joint name="je"'))
    path = folder / "mixed_mimic.urdf"
    path.write_text(text[:at] + '<mimic joint="jb" multiplier="-0.5" offset="0.1"/>' + text[at:])
    return path


def _robot(robot: str, folder: Path) -> tuple[Path, str, bool]:
    """``(URDF, its base, whether --base must say it)`` of a robot of :data:`ROBOTS` or ``mixed_mimic``."""
    if robot == "mixed_mimic":
        return mixed_mimic(folder), "floating", False
    relative, base, given = ROBOTS[robot]
    return erd(relative), base, given


@pytest.mark.parametrize("robot", [*sorted(ROBOTS), "mixed_mimic"])
def test_dynamics_equal_pinocchio_on_fixed_and_mimic_robots(robot, tmp_path):
    path, base, given = _robot(robot, tmp_path)
    tree = parse(path, base=base if given else None)  # no other flag: each imports as it is
    assert tree.base == base, (tree.base, tree.base_why)
    dyn = TreeDynamics(tree)
    ref = Reference(path, dyn)
    fns = _functions(dyn)
    g = ref.fold
    m, dt = ref.model, ref.data
    worst = dict.fromkeys([*fns, "dtau_dv", "fd_backward", "cond_M"], 0.0)
    for qq, vv, aa, tt in _states(dyn, np.random.default_rng(17)):
        qp, vp, ap = ref.q(qq), g @ vv, g @ aa
        m_full = pin.crba(m, dt, qp)
        m_full = np.triu(m_full) + np.triu(m_full, 1).T
        m_ref = g.T @ m_full @ g
        b_ref = g.T @ pin.rnea(m, dt, qp, vp, np.zeros(m.nv))
        worst["mass_matrix"] = max(worst["mass_matrix"], _rel(np.array(fns["mass_matrix"](qq)), m_ref))
        worst["bias_forces"] = max(worst["bias_forces"], _rel(np.array(fns["bias_forces"](qq, vv)).ravel(), b_ref))
        tau_ref = g.T @ pin.rnea(m, dt, qp, vp, ap)
        ours = np.array(fns["inverse_dynamics"](qq, vv, aa)).ravel()
        worst["inverse_dynamics"] = max(worst["inverse_dynamics"], _rel(ours, tau_ref))
        # without mimic joints g permutes: Pinocchio's own ABA
        a_ref = np.linalg.solve(m_ref, tt - b_ref) if dyn._mimics else g.T @ pin.aba(m, dt, qp, vp, g @ tt)
        ours = np.array(fns["forward_dynamics"](qq, vv, tt)).ravel()
        # a solve's forward error is bounded by cond(M) times its backward error: iCub's point-mass
        # bodies give cond(M) up to ~1e11, so two exact ABAs differ there by ~1e-6. What must hold is
        # that ours solves Pinocchio's equations (backward error at rounding) and, where M is well
        # conditioned, that it equals Pinocchio's answer.
        cond = float(np.linalg.cond(m_ref))
        worst["cond_M"] = max(worst["cond_M"], cond)
        worst["fd_backward"] = max(worst["fd_backward"], _backward(m_ref, b_ref, tt, ours))
        tol = max(TOL, cond * ROUNDING)  # reported as if the tolerance were TOL
        worst["forward_dynamics"] = max(worst["forward_dynamics"], _rel(ours, a_ref) * TOL / tol)
        pin.computeRNEADerivatives(m, dt, qp, vp, ap)
        d_q, d_v = (np.array(x) for x in fns["rnea_derivatives"](qq, vv, aa))
        worst["rnea_derivatives"] = max(worst["rnea_derivatives"], _rel(d_q, g.T @ dt.dtau_dq @ g))
        worst["dtau_dv"] = max(worst["dtau_dv"], _rel(d_v, g.T @ dt.dtau_dv @ g))
    record(f"dynamics_vs_pinocchio_{robot}", {"base": base, "nv": dyn.nv, "mimic": len(dyn._mimics), **worst})
    cond = worst.pop("cond_M")
    assert worst.pop("fd_backward") <= 1e-14, (cond, worst)
    assert max(worst.values()) <= TOL, (cond, worst)


def test_pinocchio_mimic_model_agrees_with_the_folded_reference():
    """Where Pinocchio's own mimic model has the algorithm (crba, rnea), it equals the fold used above."""
    path = erd(ROBOTS["panda"][0])
    dyn = TreeDynamics(parse(path, base="fixed"))
    ref = Reference(path, dyn)
    mimic = pin.buildModelFromUrdf(str(path), mimic=True)
    data = mimic.createData()
    assert mimic.nv == dyn.nv == 8 and dyn.joint_names == tuple(mimic.names[1:9])
    for qq, vv, aa, _ in _states(dyn, np.random.default_rng(2)):
        m_ref = pin.crba(mimic, data, qq)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        m_full = pin.crba(ref.model, ref.data, ref.q(qq))
        m_full = np.triu(m_full) + np.triu(m_full, 1).T
        assert _rel(ref.fold.T @ m_full @ ref.fold, m_ref) < 1e-12
        tau = ref.fold.T @ pin.rnea(ref.model, ref.data, ref.q(qq), ref.fold @ vv, ref.fold @ aa)
        assert _rel(tau, pin.rnea(mimic, data, qq, vv, aa)) < 1e-12


@pytest.mark.parametrize("robot", [*sorted(ROBOTS), "mixed_mimic"])
def test_whole_body_terms_equal_the_separate_ones_on_fixed_and_mimic_robots(robot, tmp_path):
    """:meth:`TreeDynamics.whole_body` (``Jdot v`` from the bias forces' accelerations; on a floating
    base the CoM and its Jacobian from ``M``'s and ``b``'s base rows) equals the separate functions,
    which the test above and the PyBullet suite check against their references."""
    path, base, given = _robot(robot, tmp_path)
    dyn = TreeDynamics(parse(path, base=base if given else None))
    links = [link for link in dyn.tree.links if not dyn.tree.children[link]][:6]
    q, v = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv)
    wb = dyn.whole_body(q, v, links)
    frames, (com, com_vel, com_bias) = dyn.motions(q, v, links)
    jacs = dyn.frame_jacobians(q, links)

    def outputs(*xs: ca.SX) -> list[ca.SX]:
        return [ca.vec(x) for x in xs]

    fused = [wb.mass, wb.bias, wb.com, wb.com_jacobian, wb.com_vel, wb.com_bias]
    alone = [dyn.mass_matrix(q), dyn.bias_forces(q, v), com, dyn.com_jacobian(q), com_vel, com_bias]
    for link in links:
        fused += [*wb.frames[link], wb.jacobians[link]]
        alone += [*frames[link], jacs[link]]
    f_fused = ca.Function("fused", [q, v], outputs(*fused))
    f_alone = ca.Function("alone", [q, v], outputs(*alone))
    worst = 0.0
    for qq, vv, _, _ in _states(dyn, np.random.default_rng(5)):
        for x, y in zip(f_fused(qq, vv), f_alone(qq, vv), strict=True):
            y = np.array(y)
            worst = max(worst, float(np.max(np.abs(np.array(x) - y), initial=0.0)) / max(1.0, np.max(np.abs(y))))
        if worst > 1e-12:
            break
    assert worst <= 1e-12, worst
