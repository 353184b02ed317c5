"""The rover's sweep rows (:mod:`sim.sweep`): the two circles at a desired speed and a grass grip,
with the LLT limiter on or off."""

from __future__ import annotations

import dataclasses
from functools import cache

from base.errors import BadValueError
from runtime.loader import Library
from sim.rover.run import Scenario, load_library, run
from sim.rover.scenarios import circles4, circles_ground
from sim.rover.vehicle import GRASS

#: ``limiter`` parameter -> controller variant (adaptive steering either way)
LIMITER = {"on": "adaptive", "off": "nolimit"}


@cache
def _library() -> Library:
    return load_library()


def circles(params: dict) -> Scenario:
    """The paper's circles (asphalt, then grass) at ``v_des_mps`` with grass of grip ``grass_mu``."""
    base = circles4()
    grass = dataclasses.replace(GRASS, mu=float(params.get("grass_mu", GRASS.mu)))
    v = float(params.get("v_des_mps", base.v_des))
    return dataclasses.replace(base, name="circles", ground=circles_ground(grass), v_des=v)


def row(scenario: str, params: dict, seed: int) -> dict:
    """One run: ``params`` ``v_des_mps``, ``grass_mu``, ``limiter`` (on/off), optionally ``max_time_s``."""
    if scenario != "circles":
        raise BadValueError(f"the rover sweeps scenario 'circles', not '{scenario}'")
    limiter = str(params.get("limiter", "on"))
    if limiter not in LIMITER:
        raise BadValueError(f"limiter must be one of {', '.join(LIMITER)}, not '{limiter}'")
    max_time = params.get("max_time_s")
    metrics, _ = run(
        circles(params),
        LIMITER[limiter],
        _library(),
        seed=seed % 2**32,
        max_time=None if max_time is None else float(max_time),
    )
    return metrics
