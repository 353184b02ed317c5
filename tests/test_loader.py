"""The runtime loader: shapes checked with clear errors, controller memory and the NaN guard."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from runtime.loader import ShapeError


def test_wrong_shape_is_a_clear_error(lib_double):
    f = lib_double.functions["end_points_body"]
    with pytest.raises(ShapeError, match=r"input 'theta' has shape \(11,\), expected \(12,\)"):
        f(theta=np.zeros(11))
    with pytest.raises(ShapeError, match="missing inputs"):
        f()
    with pytest.raises(ShapeError, match=r"expected \(18, 8\)"):
        lib_double.functions["sigma_min_est"](Jt=np.zeros((8, 18)))
    # A vector given as a column is the same vector; a matrix is never reshaped.
    col = f(theta=np.arange(12.0).reshape(12, 1))["p"]
    np.testing.assert_array_equal(col, f(theta=np.arange(12.0))["p"])


def test_runtime_never_imports_casadi():
    code = (
        "import sys, runtime.loader; from base import paths; "
        "assert 'casadi' not in sys.modules, 'runtime imported casadi'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_controller_step_updates_memory_and_guards_nan(sixtrack, lib_double):
    ctrl = lib_double.controllers["ctrl"]
    ctrl.reset()
    rng = np.random.default_rng(5)
    x = sixtrack.controllers[0].sample(rng)
    status, out = ctrl.step(**x)
    assert status == 0
    ref = sixtrack.function("ctrl")(**x, rho_f=np.zeros(2), dtheta_f=np.zeros(6))
    np.testing.assert_allclose(out["u"], np.array(ref["u"]).ravel(), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ctrl.memory()["rho_f"], np.array(ref["rho_f_next"]).ravel(), rtol=1e-12, atol=1e-15)
    assert np.any(ctrl.memory()["rho_f"] != 0.0)  # the sample's belts slip, so the filter moved
    before = ctrl.memory()["rho_f"].copy()
    for bad in (np.nan, np.inf, -np.inf):
        y = dict(x, theta=np.where(np.arange(12) == 4, bad, x["theta"]))
        status, out = ctrl.step(**y)
        assert status == 1  # bad input
        assert np.all(out["u"] == 0.0)  # documented safe output: stop the tracks, hold the flippers
        np.testing.assert_array_equal(ctrl.memory()["rho_f"], before)


def test_bad_output_is_caught(lib_double):
    ctrl = lib_double.controllers["ctrl"]
    ctrl.reset()
    x = {
        "pos": np.zeros(3),
        "rpy": np.zeros(3),
        "vel": np.zeros(3),
        "omega_z": 0.0,
        "theta": np.zeros(12),
        "dtheta_p": np.zeros(6),
        "belt": np.zeros(2),
        "pd": np.full(18, 1e300),
        "pd_s": np.full(18, 1e300),
        "com_d": np.zeros(3),
        "sd_max": 0.5,
        "sd_cap": 1e3,
        "dt": 0.02,
        "slip_gain": 1.0,
    }
    status, out = ctrl.step(**x)
    assert status == 2 and np.all(out["u"] == 0.0)
