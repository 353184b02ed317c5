"""Controller steps under faults: commands clamped to the model's limits, non-finite memory reset."""

from __future__ import annotations

import re

import numpy as np
import pytest

from base import paths
from base.contract import MODEL_STATUSES
from models.rover.params import load_params as rover_params
from models.sixtrack.params import load_params as sixtrack_params
from tests.conftest import library, model

CODE = {s.label: s.value for s in MODEL_STATUSES}
OK, BAD_MEMORY = CODE["ok"], CODE["bad memory"]
ROVER, SIXTRACK = rover_params(), sixtrack_params()


def casadi_step(name: str, inputs: dict, memory: dict) -> dict[str, np.ndarray]:
    """The model's CasADi controller function on step inputs and a memory, outputs raveled."""
    fn = model(name).controllers[0].function
    out = fn(**inputs, **memory)
    return {k: np.array(v).ravel() for k, v in out.items()}


def initial_memory(name: str) -> dict[str, np.ndarray]:
    return {k: np.array(v) for k, v in model(name).controllers[0].initial.items()}


def assert_step_matches_casadi(name: str, inputs: dict) -> dict[str, np.ndarray]:
    """One C step from the initial memory: status OK, outputs and next memory equal to CasADi's."""
    ctrl = library(name).controllers["ctrl"]
    ctrl.reset()
    status, out = ctrl.step(**inputs)
    assert status == OK, f"{name}: status {status} ({library(name).statuses[status]})"
    ref = casadi_step(name, inputs, initial_memory(name))
    spec = model(name).controllers[0]
    for k, v in out.items():
        np.testing.assert_allclose(np.ravel(v), ref[k], rtol=1e-12, atol=1e-12, err_msg=f"{name} output {k}")
    for mem, nxt in spec.memory.items():
        np.testing.assert_allclose(np.ravel(ctrl.memory()[mem]), ref[nxt], rtol=1e-12, atol=1e-12, err_msg=mem)
    return out


def rover_inputs(seed: int, **override: float) -> dict:
    return model("rover").controllers[0].sample(np.random.default_rng(seed)) | override


@pytest.mark.parametrize("limiter", [0.0, 1.0])
@pytest.mark.parametrize("v_des", [-1e6, -1.0, 1e6])
def test_rover_speed_command_stays_in_zero_to_cap(v_des, limiter):
    out = assert_step_matches_casadi("rover", rover_inputs(3, v_des=v_des, limiter=limiter))
    assert 0.0 <= out["v_cmd"] <= ROVER.v_cap
    if v_des < 0:
        assert out["v_cmd"] == 0.0  # no reverse
    elif not limiter:
        assert out["v_cmd"] == ROVER.v_cap


@pytest.mark.parametrize("c_ahead", [-1e3, 1e3])
def test_rover_steering_command_stays_within_delta_max(c_ahead):
    out = assert_step_matches_casadi("rover", rover_inputs(4, c_ahead=c_ahead))
    assert out["delta_cmd"] == np.sign(c_ahead) * ROVER.delta_max  # a hairpin ahead: full lock, no further


@pytest.mark.parametrize("slip_gain", [0.0, 1.0])
@pytest.mark.parametrize("seed", range(5))
def test_sixtrack_commands_stay_within_actuator_limits(seed, slip_gain):
    rng = np.random.default_rng(seed)
    x = model("sixtrack").controllers[0].sample(rng)
    far = {
        "pd": x["pd"] + rng.normal(0.0, 1e3, 18),
        "pd_s": rng.normal(0.0, 1e4, 18),
        "sd_max": 5.0,
        "belt": rng.normal(0, 50, 2),
    }
    u = assert_step_matches_casadi("sixtrack", x | far | {"slip_gain": slip_gain})["u"]
    use = np.abs(u) / np.r_[[SIXTRACK.v_track_max] * 2, [SIXTRACK.flipper_rate_max] * 6]
    assert np.all(use <= 1.0)
    if not slip_gain:  # the traction limit, when on, slows the belts further
        assert np.max(use) == pytest.approx(1.0, rel=4 * np.finfo(float).eps)  # scaled to it, to round-off


@pytest.mark.parametrize(
    ("name", "port", "index", "bad"),
    [("sixtrack", "rho_f", 0, np.nan), ("sixtrack", "dtheta_f", 5, np.inf), ("rover", "obs2", 4, np.nan),
     ("rover", "started", 0, -np.inf)],
)  # fmt: skip
def test_non_finite_memory_is_reset_and_the_next_tick_recovers(name, port, index, bad):
    spec = model(name).controllers[0]
    ctrl = library(name).controllers["ctrl"]
    x = spec.sample(np.random.default_rng(11))
    ctrl.reset()
    fresh_status, fresh = ctrl.step(**x)  # the reference: one step from freshly initialised memory
    assert fresh_status == OK
    ctrl.step(**x)  # a running memory, then corrupt one entry of it
    corrupt = np.atleast_1d(ctrl.memory()[port]).copy()
    corrupt.reshape(-1)[index] = bad
    ctrl.set_memory(**{port: corrupt})

    status, out = ctrl.step(**x)
    assert status == BAD_MEMORY
    for k, v in out.items():
        np.testing.assert_array_equal(np.ravel(v), spec.safe_output.get(k, 0.0), err_msg=f"safe output {k}")
    for k, v in initial_memory(name).items():
        np.testing.assert_array_equal(np.ravel(ctrl.memory()[k]), v, err_msg=f"memory {k} after the reset")

    status, out = ctrl.step(**x)
    assert status == OK
    for k, v in out.items():
        assert np.all(np.isfinite(v))
        np.testing.assert_array_equal(v, fresh[k], err_msg=f"output {k} after recovery")


@pytest.mark.parametrize("name", ["rover", "sixtrack"])
def test_header_and_loader_agree_on_the_status_codes(name):
    header = (paths.generated_dir() / name / f"{name}.h").read_text()
    defined = {
        m[0].lower().replace("_", " "): int(m[1]) for m in re.findall(rf"#define {name.upper()}_(\w+) (\d+)", header)
    }
    assert defined == CODE
