"""The biped's entry in :mod:`sim.robots`."""

from __future__ import annotations

from sim.biped.campaign import NAMES, campaign, walk_ticks
from sim.biped.report import section
from sim.biped.sweep import row
from sim.biped.sweep_maps import maps
from sim.campaign import Campaign, SimRobot


def _campaign(names: list[str], controllers: list[str], snapshots: bool) -> Campaign:
    return campaign(names)


def _verdict(results: dict[str, dict]) -> tuple[dict, list[str]]:
    shown = {n: {"fell": m["fell"], "steps": m["steps_completed"]} for n, m in results.items()}
    fell = [n for n, m in results.items() if m["fell"] and n != "push-max"]
    return shown, [f"the biped fell in: {', '.join(fell)}"] if fell else []


ROBOT = SimRobot("biped", tuple(NAMES), (), _campaign, _verdict, section, sweep=row, sweep_maps=maps, replay=walk_ticks)
