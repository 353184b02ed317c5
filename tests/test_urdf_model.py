"""``roughgen generate --urdf``: any URDF robot's dynamics generated, compiled and equal to Pinocchio."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from models.common.urdf import parse
from tests.conftest import copy_sources
from tests.test_generate import roughgen

pin = pytest.importorskip("pinocchio")

A1 = Path(pybullet_data.getDataPath()) / "a1" / "a1.urdf"
FEET = ["FR_toe", "FL_toe", "RR_toe", "RL_toe"]


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("urdfproject")
    copy_sources(root)
    r = roughgen(root, "generate", "--urdf", str(A1), "--name", "a1", "--frames", ",".join(FEET))
    assert r.returncode == 0, r.stderr
    return root


def test_generated_function_set(project):
    manifest = json.loads((project / "generated" / "a1" / "manifest.json").read_text())
    assert set(manifest["functions"]) == {
        "mass_matrix",
        "bias_forces",
        "com",
        "frame_pose",
        "frame_jacobian",
        "frame_jdot_v",
    }
    settings = (project / "models" / "a1" / "frames.toml").read_text()
    assert settings.count('"') == 2 * len(FEET) + 2 and 'base = "floating"' in settings
    r = roughgen(project, "generate", "--check")
    assert r.returncode == 0, r.stdout + r.stderr


def test_generated_c_equals_pinocchio(project):
    """The compiled C (``roughgen eval --backend c``) against crba, rnea and the frame Jacobian."""
    model = pin.buildModelFromUrdf(str(A1), pin.JointModelFreeFlyer())
    data = model.createData()
    ours = [j.name for j in parse(A1).moving]
    theirs = [model.names[i] for i in range(2, model.njoints)]  # A1: all revolute (one q each)
    perm = [ours.index(n) for n in theirs]  # Pinocchio's joint k is our joint perm[k]
    full = np.concatenate([np.arange(6), 6 + np.array(perm)])
    rng = np.random.default_rng(11)
    quat = rng.normal(size=4)
    q = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-1, 1, len(ours))])
    v = rng.normal(size=model.nv)
    q_pin, v_pin = np.concatenate([q[:7], q[7:][perm]]), v[full]

    def c_eval(fn: str, **inputs) -> dict:
        payload = json.dumps({k: x.tolist() for k, x in inputs.items()})
        r = roughgen(project, "eval", "a1", fn, "--inputs", payload, "--backend", "c")
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    m_ref = pin.crba(model, data, q_pin)
    m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
    m_c = np.array(c_eval("mass_matrix", q=q)["M"])[np.ix_(full, full)]
    np.testing.assert_allclose(m_c, m_ref, rtol=1e-9, atol=1e-12)
    b_ref = pin.rnea(model, data, q_pin, v_pin, np.zeros(model.nv))
    np.testing.assert_allclose(np.ravel(c_eval("bias_forces", q=q, v=v)["b"])[full], b_ref, rtol=1e-9, atol=1e-9)
    pin.computeJointJacobians(model, data, q_pin)
    pin.updateFramePlacements(model, data)
    jac = np.array(c_eval("frame_jacobian", q=q)["J"])
    for k, foot in enumerate(FEET):
        ref = pin.getFrameJacobian(model, data, model.getFrameId(foot), pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac[6 * k : 6 * k + 6][:, full], ref, atol=1e-12)


def test_malformed_urdf_is_refused_and_leaves_nothing(project, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(A1.read_text().replace('type="revolute"', 'type="screw"', 1))
    r = roughgen(project, "generate", "--urdf", str(bad), "--name", "broken")
    assert r.returncode != 0 and "type 'screw'" in r.stderr
    assert not (project / "models" / "broken").exists() and not (project / "generated" / "broken").exists()
    r = roughgen(project, "generate", "--urdf", str(A1), "--name", "sixtrack")
    assert r.returncode == 2 and "roughgen did not write" in r.stderr
