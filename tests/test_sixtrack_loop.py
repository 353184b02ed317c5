"""The six-track closed loop end to end: the generated controller crosses the trench, equal to CasADi."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import UnknownNameError
from models.sixtrack.params import load_params
from sim.sixtrack import run as runner
from tests.conftest import record

P = load_params()


@pytest.fixture(scope="module")
def trench_run():
    lib = runner.load_library()
    return runner.run(runner.scenario("trench"), "unified", lib, keep_inputs=True)


def test_generated_controller_crosses_the_trench(trench_run):
    metrics, _ = trench_run
    assert metrics["crossed"] and not metrics["tipped"], metrics
    assert set(metrics["status_counts"]) == {"0"}
    assert metrics["mean_flipper_err_m"] < 0.05
    # the controller's CPU time per tick is a timing, so it is recorded here, not asserted
    kept = ("time_s", "mean_flipper_err_m", "mean_com_err_m", "deadline_misses", "compute_us_median")
    record("sixtrack_trench_e2e", {k: metrics[k] for k in kept})


def test_loop_commands_equal_the_casadi_controller(trench_run, sixtrack):
    """Replay the logged sensor inputs through the CasADi function: the C loop's commands are its own."""
    _, log = trench_run
    ctrl = sixtrack.controllers[0]
    f = ctrl.function
    memory = {k: np.array(v, dtype=float) for k, v in ctrl.initial.items()}
    worst = 0.0
    for k, x in enumerate(log.inputs):
        out = f(**x, **memory)
        for mem_in, mem_out in ctrl.memory.items():
            memory[mem_in] = np.array(out[mem_out]).ravel()
        u = np.array(out["u"]).ravel()
        worst = max(worst, float(np.max(np.abs(u - log.cmd[k]))))
    assert len(log.inputs) == len(log.t) > 500
    assert worst < 1e-12, worst
    record("sixtrack_loop_vs_casadi", {"ticks": len(log.inputs), "max_abs_diff": worst})


def test_the_manual_operator_does_not_hang_on_a_short_steps_edge():
    """The short step (1.2 m) is shorter than the machine: the operator sees the drop beyond it while
    the centre tracks are still at its near edge. With the tail pushed up they get over it (the step
    spans x = 5.0 to 6.2 m); with the rear tracks flat the machine stopped with its CoM at 4.8 m."""
    metrics, log = runner.run(runner.scenario("short-step"), "manual", speed=0.5, max_time=20.0)
    assert not metrics["tipped"]
    assert log.pos[-1, 0] > 6.5, metrics["progress_m"]


def test_unknown_scenario_and_controller_are_named():
    with pytest.raises(UnknownNameError, match="unknown six-track scenario 'moon'"):
        runner.scenario("moon")
    with pytest.raises(UnknownNameError, match="unknown controller 'joystick'"):
        runner.make_controller("joystick", P, None, None)  # type: ignore[arg-type]


def test_cli_names_unknown_scenarios():
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "roughgen.cli", "sim", "sixtrack-moon"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 2
    assert "unknown scenario 'sixtrack-moon'" in r.stderr and "sixtrack-trench" in r.stderr
