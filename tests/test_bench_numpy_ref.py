"""The plain numpy reference (bench/numpy_ref.py) against the CasADi model; the C timing harness builds and runs."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import pytest

from bench import numpy_ref
from bench.harness import time_c
from codegen.registry import load_model

N_CASES = 100
RTOL = ATOL = 1e-9
P = numpy_ref.REF.p


@pytest.fixture(scope="module")
def model() -> Any:
    return load_model("sixtrack")


def _flat(values: Any) -> list[np.ndarray]:
    """CasADi (DM or tuple of DM) or numpy (array, float or tuple) outputs as flat row-major arrays."""
    items = values if isinstance(values, (tuple, list)) else (values,)
    return [np.asarray(v.full() if isinstance(v, ca.DM) else v, dtype=float).ravel() for v in items]


def _compare(cas: Callable[..., Any], ref: Callable[..., Any], args: list[Any]) -> None:
    got, want = _flat(ref(*args)), _flat(cas(*args))
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=RTOL, atol=ATOL)


def _config(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return rng.uniform(-1.5, 1.5, 12), rng.uniform(-0.6, 0.6, 3), rng.uniform(-0.5, 0.5, 2)


@pytest.mark.parametrize("name", ["end_points_body", "leg_jacobians"])
def test_leg_kinematics(model: Any, name: str) -> None:
    rng = np.random.default_rng(1)
    for _ in range(N_CASES):
        _compare(model.function(name), getattr(numpy_ref, name), [rng.uniform(-np.pi, np.pi, 12)])


@pytest.mark.parametrize("name", ["jac_system", "jac_split"])
def test_system_jacobian(model: Any, name: str) -> None:
    rng = np.random.default_rng(2)
    for _ in range(N_CASES):
        _compare(model.function(name), getattr(numpy_ref, name), list(_config(rng)))


def test_slip_ratios(model: Any) -> None:
    rng = np.random.default_rng(3)
    edge = [[0.0, 0.0], [0.4, 0.4], [1.0, -1.0], [-0.3, 0.7], [0.01, -0.02], [-1.0, -0.2]]
    cases = edge + [list(rng.normal(0, 1, 2)) for _ in range(N_CASES)]
    for v in cases:
        _compare(model.function("slip_ratios"), numpy_ref.slip_ratios, [np.array(v)])


def test_sigma_min_and_dls_pinv(model: Any) -> None:
    rng = np.random.default_rng(4)
    jac_split = model.function("jac_split")
    damped = 0
    for _ in range(N_CASES):
        jt = np.asarray(jac_split(*_config(rng))[0].full())
        _compare(model.function("sigma_min_est"), numpy_ref.sigma_min_est, [jt])
        eps, lam = rng.uniform(0.01, 0.6), rng.uniform(0.01, 0.3)
        _compare(model.function("dls_pinv"), numpy_ref.dls_pinv, [jt, eps, lam])
        damped += numpy_ref.sigma_min_est(jt) < eps
    assert 0 < damped < N_CASES  # both branches of the adaptive damping were exercised


def test_ctrl(model: Any) -> None:
    rng = np.random.default_rng(5)
    for _ in range(N_CASES):
        theta, rpy, _ = _config(rng)
        pos = rng.normal(0, 1, 3)
        pts = numpy_ref.end_points_body(theta).reshape(6, 3)
        # a few large errors saturate the command; belts below v_eps use the slip law
        pd = (pos + pts @ numpy_ref.rot_rpy(rpy).T).ravel() + rng.normal(0, rng.choice([0.05, 1.0]), 18)
        belt = np.where(rng.random(2) < 0.2, 0.01, rng.uniform(-0.6, 0.6, 2))
        vel, omega_z = rng.normal(0, 0.4, 3), rng.normal(0, 0.3)
        # the pace: the plan's fastest, a cap or none, the CoM's place near or far, memory anywhere
        com_d = pos + rng.normal(0, rng.choice([0.05, 0.5]), 3)
        pace = [rng.uniform(0.02, 0.8), rng.choice([rng.uniform(0.1, 0.8), 1e3]), 0.02]
        args = [pos, rpy, vel, omega_z, theta, rng.normal(0, 0.3, 6), belt, pd, rng.normal(0, 0.4, 18), com_d, *pace]
        args += [float(rng.integers(0, 2)), rng.uniform(-0.4, 0.4, 2), rng.normal(0, 0.2, 6)]
        args += [rng.uniform(0.0, 50.0), rng.uniform(0.0, 0.8)]
        _compare(model.function("ctrl"), numpy_ref.ctrl, args)


def test_reference_with_other_params() -> None:
    """A reference built for modified parameters differs, so the numbers really come from the params."""
    from dataclasses import replace

    other = numpy_ref.SixTrackRef(replace(P, L=P.L + 0.1))
    theta = np.zeros(12)
    assert not np.allclose(other.end_points_body(theta), numpy_ref.end_points_body(theta))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not on PATH")
@pytest.mark.parametrize("name", ["slip_ratios", "ctrl"])
def test_c_harness_builds_and_runs(name: str) -> None:
    res = time_c("sixtrack", name, samples=5, target_ns=1_000)
    assert res["median_ns"] > 0
    assert res["p99_ns"] >= res["median_ns"]
    assert res["batch"] >= 1
