"""Rover scenarios: the paper's two circles (asphalt, then grass) at 4 and 6 m/s, and traversability."""

from __future__ import annotations

from sim.rover.paths import two_circles
from sim.rover.run import Scenario
from sim.rover.vehicle import ASPHALT, GRASS, Ground, Surface

RADIUS = 7.0
STRAIGHT = 10.0


def circles_ground(grass: Surface = GRASS) -> Ground:
    """Asphalt under the first straight and the right loop (below the x axis), wet grass from the middle
    of the straight between the loops on and under the whole left loop (above the x axis)."""
    split = STRAIGHT + STRAIGHT / 2
    return Ground(ASPHALT, ((grass, (split, 1e3, -0.5, 1e3)), (grass, (-1e3, 1e3, 0.5, 1e3))))


def circles4() -> Scenario:
    return Scenario(
        name="circles4",
        doc="two circles (right on asphalt, left on grass), 4 m/s desired, LLT limit 0.3",
        path=two_circles(RADIUS, STRAIGHT),
        ground=circles_ground(),
        v_des=4.0,
        llt_limit=0.3,
    )


def circles6() -> Scenario:
    return Scenario(
        name="circles6",
        doc="the same circles, 6 m/s desired, LLT limit 0.4",
        path=two_circles(RADIUS, STRAIGHT),
        ground=circles_ground(),
        v_des=6.0,
        llt_limit=0.4,
    )


SCENARIOS = {s.name: s for s in (circles4(), circles6())}
#: The traversability comparison (several candidate paths per run, see :mod:`sim.rover.traverse`).
TRAVERSE = "traverse"
NAMES = [*SCENARIOS, TRAVERSE]
