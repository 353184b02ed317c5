"""The rover's entry in :mod:`sim.robots`."""

from __future__ import annotations

from sim.campaign import Campaign, SimRobot
from sim.rover.campaign import campaign
from sim.rover.report import section
from sim.rover.run import VARIANTS
from sim.rover.scenarios import NAMES
from sim.rover.sweep import row
from sim.rover.sweep_maps import maps


def _campaign(names: list[str], variants: list[str], snapshots: bool) -> Campaign:
    return campaign(names, variants or list(VARIANTS))


def _verdict(results: dict[str, dict[str, dict]]) -> tuple[dict, list[str]]:
    shown = {s: {v: m["crossed"] for v, m in r.items()} for s, r in results.items()}
    rolled = [f"{s}/{v}" for s, r in results.items() for v, m in r.items() if v != "nolimit" and m.get("rollover")]
    return shown, [f"rolled over with the LLT limiter on: {', '.join(rolled)}"] if rolled else []


ROBOT = SimRobot("rover", tuple(NAMES), tuple(VARIANTS), _campaign, _verdict, section, sweep=row, sweep_maps=maps)
