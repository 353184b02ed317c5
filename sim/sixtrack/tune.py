"""Tune the baselines honestly, on the same courses the controllers are compared on.

A baseline drives at one speed everywhere (that is what makes it a baseline),
so its speed is its main setting. ``roughgen sim sixtrack-tune`` works in three
stages, the last of which sets nothing:

1. speed: both baselines at every speed of :data:`GRID` on every course (the
   decoupled tracker at its starting look-ahead :data:`LOOKAHEAD_START`); per
   baseline, the speed that crosses the most courses without tipping, the
   fastest among equals;
2. look-ahead: the decoupled tracker's pure pursuit at that speed, at every
   look-ahead of :data:`LOOKAHEAD_GRID` on every course; the look-ahead that
   crosses the most courses, then the lowest mean CoM error over the courses.
   A long look-ahead cuts corners (on a circle of radius R pure pursuit settles
   about ``R - sqrt(R^2 - l^2)`` inside), a short one overshoots on the way
   back to the route; its path tracking is what the tracker is for;
3. faster machines: the decoupled tracker, at its look-ahead, on machines
   whose belt speed limit is each of :data:`FASTER` (above the model's), at
   that limit, on every course. It is not a setting: it answers whether the
   tracker drives at the limit only because the machine is slow. Where a
   constant-speed tracker crosses every course at the limit, it laps near the
   least time the limit allows, and no controller can beat it by much
   (the report sets its laps beside that bound).

The tables go to :data:`RESULT` (``sim/sixtrack/tune.json``, kept with the
code: :mod:`sim.sixtrack.run` drives the baselines with its choices, and the
report prints its tables).
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from base.owned import write_file
from models.sixtrack.params import load_params
from sim.sixtrack.run import plan_for, run, scenario
from sim.sixtrack.scenarios import SCENARIOS
from sim.sixtrack.tuned import BASELINES, RESULT

GRID = (0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.75, 0.8)
#: [m] the decoupled tracker's pure-pursuit look-ahead: where its speed tune starts, and the grid of
#: its second stage
LOOKAHEAD_START = 1.5
LOOKAHEAD_GRID = (0.5, 0.65, 0.8, 1.0, 1.2, 1.5)
#: [m/s] belt speed limits of the third stage's faster machines
FASTER = (1.0, 1.2, 1.6)
KEPT = ("crossed", "tipped", "time_s", "mean_com_err_m", "max_slip_norm_m")


def _one(course: str, controller: str, speed: float, lookahead: float | None, belt_max: float | None) -> dict:
    """One run; ``belt_max``, if given, is the belt speed limit of the machine (the model's if not)."""
    scn = scenario(course)
    plan = None if belt_max is None else plan_for(scn, replace(load_params(), v_track_max=belt_max))
    metrics, _ = run(scn, controller, speed=speed, lookahead=lookahead, plan=plan)
    return metrics


def crossings(by_course: dict[str, dict]) -> int:
    """How many courses one setting crossed without tipping."""
    return sum(bool(m["crossed"]) for m in by_course.values())


def mean_com_err(by_course: dict[str, dict]) -> float:
    """One setting's mean CoM error, averaged over its courses [m] (what the look-ahead rule ranks)."""
    return sum(m["mean_com_err_m"] for m in by_course.values()) / len(by_course)


def _most_crossed(table: dict[str, dict[str, dict]]) -> list[float]:
    """The settings of ``table`` that cross the most courses; none if no setting crosses any."""
    score = {float(x): crossings(by_course) for x, by_course in table.items()}
    best = max(score.values(), default=0)
    return [x for x, n in score.items() if n == best] if best > 0 else []


def choose(table: dict[str, dict[str, dict]]) -> float | None:
    """The speed crossing the most courses (the fastest among equals); ``None`` if none crosses any."""
    top = _most_crossed(table)
    return max(top) if top else None


def choose_lookahead(table: dict[str, dict[str, dict]]) -> float | None:
    """The look-ahead crossing the most courses, the lowest mean CoM error over the courses among
    equals; ``None`` if none crosses any."""
    top = _most_crossed(table)
    return min(top, key=lambda la: mean_com_err(table[f"{la:g}"])) if top else None


Work = tuple[str, str, float, float | None, float | None]


def _sweep(work: list[Work], jobs: int, stage: str) -> dict[Work, dict]:
    """Every ``(course, controller, speed, lookahead, belt_max)`` of ``work``, in parallel, with progress."""
    done: dict[Work, dict] = {}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_one, *w): w for w in work}
        for fut in as_completed(futures):
            w = course, controller, speed, lookahead, belt_max = futures[fut]
            metrics = fut.result()
            m = done[w] = {k: metrics[k] for k in KEPT}
            setting = f"{speed:g} m/s" + ("" if lookahead is None else f", look-ahead {lookahead:g} m")
            setting += "" if belt_max is None else f", belt limit {belt_max:g} m/s"
            print(
                f"[{stage} {len(done)}/{len(work)}] {controller} at {setting} on {course}: "
                f"{'crossed' if m['crossed'] else 'did not cross'} ({m['time_s']:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    return done


def tune(
    courses: list[str] | None = None,
    jobs: int = 2,
    out: Path | None = None,
    grid: tuple[float, ...] = GRID,
    lookahead_grid: tuple[float, ...] = LOOKAHEAD_GRID,
    faster: tuple[float, ...] = FASTER,
) -> dict:
    courses = courses or list(SCENARIOS)
    start = {"decoupled": LOOKAHEAD_START, "manual": None}
    work: list[Work] = [(course, c, v, start[c], None) for c in BASELINES for v in grid for course in courses]
    runs = _sweep(work, jobs, "speed")
    table = {c: {f"{v:g}": {k: runs[(k, c, v, start[c], None)] for k in courses} for v in grid} for c in BASELINES}
    chosen = {c: choose(table[c]) for c in BASELINES}
    result: dict = {
        "courses": courses,
        "grid": list(grid),
        "rule": "most courses crossed without tipping, then the fastest",
        "runs": table,
        "chosen_speed": chosen,
    }
    v = chosen["decoupled"]
    if v is not None:
        todo: list[Work] = [(k, "decoupled", v, la, None) for la in lookahead_grid for k in courses]
        runs.update(_sweep([w for w in todo if w not in runs], jobs, "look-ahead"))  # the start's runs are done
        by_la = {f"{la:g}": {k: runs[(k, "decoupled", v, la, None)] for k in courses} for la in lookahead_grid}
        reach = choose_lookahead(by_la)
        result["lookahead"] = {
            "speed": v,
            "grid": list(lookahead_grid),
            "rule": "most courses crossed without tipping, then the lowest mean CoM error over the courses",
            "runs": by_la,
            "chosen": reach,
        }
        if reach is not None and faster:
            todo = [(k, "decoupled", b, reach, b) for b in faster for k in courses]
            runs.update(_sweep(todo, jobs, "faster"))
            result["faster"] = {
                "lookahead": reach,
                "grid": list(faster),
                "rule": "the decoupled tracker at the belt speed limit of a machine that fast",
                "runs": {f"{b:g}": {k: runs[(k, "decoupled", b, reach, b)] for k in courses} for b in faster},
            }
    path = out or RESULT
    write_file(path, json.dumps(result, indent=2) + "\n")
    return result
