"""The six-track robot's entry in :mod:`sim.robots`."""

from __future__ import annotations

import json

from base import paths
from sim.campaign import Campaign, SimRobot, Standalone, run_campaigns
from sim.sixtrack import spread
from sim.sixtrack.campaign import campaign
from sim.sixtrack.report import section, spread_lines
from sim.sixtrack.run import CONTROLLERS
from sim.sixtrack.scenarios import SCENARIOS
from sim.sixtrack.sweep import row
from sim.sixtrack.sweep_maps import maps
from sim.sixtrack.tune import tune


def _campaign(names: list[str], controllers: list[str], snapshots: bool) -> Campaign:
    return campaign(names, controllers or list(CONTROLLERS), snapshots=snapshots)


def _verdict(results: dict[str, dict[str, dict]]) -> tuple[dict, list[str]]:
    shown = {s: {c: m["crossed"] for c, m in r.items()} for s, r in results.items()}
    failed = [f"{s}/{c}" for s, r in results.items() for c, m in r.items() if c == "unified" and not m["crossed"]]
    return shown, [f"the unified controller did not cross: {', '.join(failed)}"] if failed else []


def _tune(jobs: int) -> int:
    result = tune(jobs=jobs)
    chosen = {"speed": result["chosen_speed"], "decoupled_lookahead": result.get("lookahead", {}).get("chosen")}
    print(json.dumps(chosen, indent=2))
    return 0


def _spread(jobs: int) -> int:
    (summary,) = run_campaigns([spread.campaign()], jobs=jobs)
    print("\n".join(spread_lines(paths.out_dir())))
    crossed = all(m["crossed"] for r in summary["runs"].values() for m in r.get("unified", {}).values())
    return 0 if crossed else 3


ROBOT = SimRobot(
    name="sixtrack",
    scenarios=tuple(SCENARIOS),
    controllers=tuple(CONTROLLERS),
    campaign=_campaign,
    verdict=_verdict,
    section=section,
    alone={
        "sixtrack-tune": Standalone("it re-tunes the baselines the other runs use", _tune),
        "sixtrack-spread": Standalone("it reruns the runs behind the claims at other start poses", _spread),
    },
    sweep=row,
    sweep_maps=maps,
)
