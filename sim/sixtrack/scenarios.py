"""The six-track courses, after the paper's experiments (section 6), sized for this machine.

Each course is terrain (prisms over a floor), a 2-D route, a start pose and a
plan configuration. Dimensions that the paper gives are kept (step heights,
slope angles, trench width and depth, the start offset of the S-curve); lengths
are shortened where the paper's courses are longer than needed to show the
same event, so the full set runs in a few minutes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.sixtrack.planner import PlanConfig
from sim.terrain import Prism, Terrain, block, ramp, slab_with_holes


@dataclass(frozen=True)
class Scenario:
    name: str
    doc: str
    terrain: Terrain
    waypoints: np.ndarray
    start: tuple[float, float, float]  # x, y, yaw [rad]
    plan: PlanConfig = field(default_factory=PlanConfig)
    timeout_extra_s: float = 40.0  # allowed on top of the plan's duration


def _slope_hill(x0: float, y: float, width: float, height: float, top: float, angle: float = 30.0) -> list[Prism]:
    """A ramp up at ``angle`` degrees, a flat top ``top`` long, and a ramp down (along +x at ``y``)."""
    run = height / math.tan(math.radians(angle))
    return [
        ramp(x0, y, 0.0, run, width, 0.0, height, floor=-0.5),
        block(x0 + run + top / 2, y, top, width, height),
        ramp(x0 + run + top, y, 0.0, run, width, height, 0.0, floor=-0.5),
    ]


def s_curve() -> Scenario:
    prisms = [
        *_slope_hill(7.0, 0.0, 4.0, 0.35, 4.8),  # slope obstacle: 30 degrees, 6 m long, 4 m wide
        block(26.0, 5.0, 6.0, 8.0, 0.35),  # step obstacle: 0.35 m high, 6 m long, 8 m wide
    ]
    return Scenario(
        name="s-curve",
        doc="0.35 m step and a 30 degree slope on an S-shaped route; start 2 m off the route, heading 30 degrees off",
        terrain=Terrain(tuple(prisms), (-4.0, 36.0, -6.0, 11.0)),
        waypoints=np.array([[0.0, 0.0], [14.5, 0.0], [20.0, 5.0], [33.0, 5.0]]),
        start=(0.0, -2.0, math.radians(30.0)),
        # the bends are driven slowly and eased in: they start up to 4 m before each waypoint (so the
        # first begins on the hill's top, not on its way down; the two waypoints after the hill are
        # 7.4 m apart, so there the bends meet in an S) and the route is low-passed over 2 m. In a bend
        # the machine stands on two diagonal tracks (the scrub of the front and rear tracks twists it),
        # and the loaded front cantilever's deflection, which its flipper can take out only in part,
        # sets the flat-part error. Bends this gentle keep its maximum under the 0.02 m bound with a
        # margin that a few millimetres of start offset do not use up (with 3 m and 1 m they did)
        plan=PlanConfig(turn_rate_max=0.08, corner=4.0, route_smooth=2.0),
    )


def single_step() -> Scenario:
    # four 0.2 m steps, 2 m long and 2 m wide, under the left tracks only: up, up, down, down
    heights = [0.2, 0.4, 0.2]
    prisms = [block(5.0 + 2.0 * k + 1.0, 1.2, 2.0, 2.0, h) for k, h in enumerate(heights)]
    return Scenario(
        name="single-step",
        doc="four 0.2 m steps (up, up, down, down) under the left tracks only; the right tracks stay on the ground",
        terrain=Terrain(tuple(prisms), (-4.0, 18.0, -4.0, 4.0)),
        waypoints=np.array([[0.0, 0.0], [15.0, 0.0]]),
        start=(0.0, 0.0, 0.0),
    )


def trench() -> Scenario:
    bounds = (-4.0, 16.0, -4.0, 4.0)
    hole = (6.0, 6.8, -1.5, 1.5)  # 0.8 m wide along the route, 3 m long across it
    return Scenario(
        name="trench",
        doc="a trench 0.8 m wide and 0.4 m deep across the route",
        terrain=Terrain(tuple(slab_with_holes(bounds, [hole])), bounds, floor=-0.4),
        waypoints=np.array([[0.0, 0.0], [12.0, 0.0]]),
        start=(0.0, 0.0, 0.0),
    )


def short_step() -> Scenario:
    run = 2.5 / math.tan(math.radians(30.0))  # a 30 degree slope, 5 m along its surface
    prisms = [
        block(5.6, 0.0, 1.2, 4.0, 0.4),  # short step: 0.4 m high, 1.2 m long, 4 m wide
        ramp(10.0, 0.0, 0.0, run, 4.0, 0.0, 2.5, floor=-0.5),
        block(10.0 + run + 2.0, 0.0, 4.0, 4.0, 2.5, floor=-0.5),
    ]
    return Scenario(
        name="short-step",
        doc="a 0.4 m short step, then a 30 degree slope 5 m long onto a plateau",
        terrain=Terrain(tuple(prisms), (-4.0, 22.0, -4.0, 4.0)),
        waypoints=np.array([[0.0, 0.0], [10.0 + run + 2.5, 0.0]]),
        start=(0.0, 0.0, 0.0),
    )


def _stadium(length: float, radius: float, step: float = 0.25) -> np.ndarray:
    """Waypoints of a closed stadium lap: east along y = 0, a half circle, west along y = 2 radius, back."""
    south = [(x, 0.0) for x in np.arange(0.0, length, step)]
    east = [
        (length + radius * math.sin(a), radius - radius * math.cos(a)) for a in np.arange(0.0, math.pi, step / radius)
    ]
    north = [(x, 2 * radius) for x in np.arange(length, 0.0, -step)]
    west = [(-radius * math.sin(a), radius + radius * math.cos(a)) for a in np.arange(0.0, math.pi, step / radius)]
    return np.array([*south, *east, *north, *west, (0.0, 0.0)])


def circuit() -> Scenario:
    """A lap of a stadium-shaped field: a short step, a trench and a slope, like the paper's Figure 10."""
    length, radius = 12.0, 4.0
    bounds = (-radius - 3.0, length + radius + 3.0, -4.0, 2 * radius + 4.0)
    hole = (9.0, 9.8, -1.5, 1.5)  # trench across the south straight: 0.8 m along the route, 3 m across
    prisms = [
        *slab_with_holes(bounds, [hole]),
        block(4.0, 0.0, 1.2, 3.0, 0.3),  # short step on the south straight
        *_slope_hill(3.5, 2 * radius, 3.0, 0.35, 2.0),  # 30 degree slope up and down on the north straight
    ]
    return Scenario(
        name="circuit",
        doc="a closed stadium lap with a short step, a trench and a slope",
        terrain=Terrain(tuple(prisms), bounds, floor=-0.4),
        waypoints=_stadium(length, radius),
        start=(0.0, 0.0, 0.0),
        # the bends in the turn pose: in the drive pose the machine scrubs round them on its front and
        # rear tracks
        plan=PlanConfig(turn_rate_max=0.4, corner=0.1, turn_tilt=0.2),
    )


SCENARIOS = {s.name: s for s in (s_curve(), single_step(), trench(), short_step(), circuit())}
