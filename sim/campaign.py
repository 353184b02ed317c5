"""What every robot's scenario campaign shares: atomic run folders, parallel runs, summaries."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from base.owned import filled
from base.say import say


def cell(v: object, digits: int = 3) -> str:
    """A report table cell: '-' for missing, yes/no for flags, ``digits`` decimals for floats."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


@contextmanager
def atomic_dir(final: Path) -> Iterator[Path]:
    """A folder to fill with a run's files, swapped in at ``final`` only once the block completes
    (:func:`base.owned.filled`: ``final`` must be new or an earlier run's, marked and unedited)."""
    with filled(final, "sim", how="move your files out of the run folder, or remove it") as tmp:
        yield tmp


@dataclass
class Campaign:
    """One robot's runs: ``fn(scenario, variant)`` for every pair, then ``finish`` on their results.

    ``cost`` guesses at a run's length in the robot's own terms (only the order matters);
    ``finish`` gets the results by scenario and variant (summaries, figures over several runs) and
    its return value is the campaign's.
    """

    robot: str
    fn: Callable[[str, str], dict]
    pairs: list[tuple[str, str]]
    cost: Callable[[str, str], float] | None = None
    finish: Callable[[dict[str, dict[str, dict]]], Any] | None = None


def _longest_first(c: Campaign) -> list[tuple[str, str]]:
    cost = c.cost
    return c.pairs if cost is None else sorted(c.pairs, key=lambda sv: -cost(*sv))


def run_campaigns(campaigns: list[Campaign], jobs: int) -> list[Any]:
    """Every campaign's runs in one pool of ``jobs`` processes; each campaign's result, in order.

    The runs are handed out campaign by campaign in the order given, each campaign's longest runs
    first, so no long run is left alone at the end while a worker idles, and a worker done with one
    robot's runs starts the next robot's instead of waiting for the other workers. Put the robot
    with the shortest runs last.
    """
    order = [(k, s, v) for k, c in enumerate(campaigns) for s, v in _longest_first(c)]
    counts = ", ".join(f"{len(c.pairs)} {c.robot}" for c in campaigns)
    say(f"sim: {counts} run(s) on {jobs} worker(s)")
    results: list[dict[str, dict[str, dict]]] = [{} for _ in campaigns]
    if jobs <= 1:
        for k, s, v in order:
            results[k].setdefault(s, {})[v] = campaigns[k].fn(s, v)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:  # hands the runs out in submission order
            futures = {pool.submit(campaigns[k].fn, s, v): (k, s, v) for k, s, v in order}
            for fut in as_completed(futures):
                k, s, v = futures[fut]
                results[k].setdefault(s, {})[v] = fut.result()
    return [c.finish(r) if c.finish else r for c, r in zip(campaigns, results, strict=True)]


def merge_summary(folder: Path, runs: dict[str, dict]) -> dict[str, dict]:
    """Add ``runs`` to ``folder/summary.json`` (runs of other variants stay) and return the whole."""
    summary = folder / "summary.json"
    merged = json.loads(summary.read_text()) if summary.is_file() else {}
    merged.update(runs)
    folder.mkdir(parents=True, exist_ok=True)
    summary.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    return merged


#: A robot's judgement of its campaign's results: what to print, and one line per failure.
Verdict = Callable[[Any], tuple[dict, list[str]]]


@dataclass(frozen=True)
class Standalone:
    """A ``roughgen sim`` name that runs on its own (a tune, a spread): why, and ``run(jobs) -> exit status``."""

    why: str
    run: Callable[[int], int]


@dataclass(frozen=True)
class SimRobot:
    """A simulated robot as ``roughgen sim`` and ``roughgen report`` see it, registered once in
    :mod:`sim.robots`.

    ``campaign(scenarios, controllers, snapshots)`` plans the runs (``controllers`` empty: all of them);
    ``controllers`` empty means one controller (``--controller`` does not apply); ``section(out)`` is
    the robot's part of ``out/report.md``; ``alone`` the names that run on their own.
    """

    name: str
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    campaign: Callable[[list[str], list[str], bool], Campaign]
    verdict: Verdict
    section: Callable[[Path], list[str]]
    alone: dict[str, Standalone] = field(default_factory=dict)
    #: ``sweep(scenario, params, seed) -> metrics``: one row of a robustness sweep (:mod:`sim.sweep`),
    #: a pure function of its arguments and the code; ``None`` if the robot has no sweeps.
    sweep: Callable[[str, dict, int], dict] | None = None
    #: ``sweep_maps(scenario, rows, folder) -> pictures``: the maps of a finished sweep's rows (dicts of
    #: the table). Kept out of the row function's module, so a change of a map does not rerun the rows
    sweep_maps: Callable[[str, list[dict], Path], list[Path]] | None = None
    #: ``replay(n) -> inputs``: the target tick's inputs of ``n`` consecutive ticks of a run, logged in
    #: the simulation, which ``roughgen run-target`` replays in order on the target (warm-started as on
    #: the robot); ``None`` if the robot has none.
    replay: Callable[[int], list[dict[str, np.ndarray]]] | None = None
