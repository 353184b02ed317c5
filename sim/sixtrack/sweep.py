"""The six-track's sweep rows (:mod:`sim.sweep`): a course driven by one controller at one speed, the
cap on the unified controller's own pace, the cruise speed for the baselines."""

from __future__ import annotations

from functools import cache

import numpy as np

from base.errors import BadValueError, UnknownNameError
from runtime.loader import Library
from sim.sixtrack.run import CONTROLLERS, load_library, run, scenario
from sim.sixtrack.scenarios import Scenario
from sim.terrain import Terrain, block


@cache
def _library() -> Library:
    return load_library()


def step(height: float) -> Scenario:
    """One step across the route, ``height`` high, 2 m long and 4 m wide, then flat ground again."""
    return Scenario(
        name="step",
        doc=f"a {height:g} m step, 2 m long, across the route",
        terrain=Terrain((block(5.6, 0.0, 2.0, 4.0, height),), (-4.0, 14.0, -4.0, 4.0)),
        waypoints=np.array([[0.0, 0.0], [11.0, 0.0]]),
        start=(0.0, 0.0, 0.0),
    )


def row(name: str, params: dict, seed: int) -> dict:
    """One run. Scenario ``speed``: ``params`` ``course``, ``controller`` and ``speed_mps``; the unified
    controller sets its own pace, at most ``speed_mps`` anywhere, a baseline cruises at it.
    Scenario ``step``: the unified controller over a step ``step_m`` high with belts of
    grip ``belt_mu`` (friction along the belt). The simulation is deterministic: ``seed`` is not used."""
    if name == "step":
        metrics, _ = run(step(float(params["step_m"])), "unified", _library(), grip=float(params["belt_mu"]))
        return metrics
    if name != "speed":
        raise BadValueError(f"the six-track sweeps scenario 'speed' or 'step', not '{name}'")
    controller, v = str(params["controller"]), float(params["speed_mps"])
    if controller not in CONTROLLERS:
        raise UnknownNameError(f"unknown controller '{controller}' (known: {', '.join(CONTROLLERS)})")
    metrics, _ = run(scenario(str(params["course"])), controller, _library(), speed=v)
    return metrics
