"""Tune the baselines' speeds honestly, on the same courses the controllers are compared on.

A baseline drives at one speed everywhere (that is what makes it a baseline),
so its speed is its main setting. ``roughgen sim sixtrack-tune`` drives both
baselines at every speed of :data:`GRID` on every course and picks, per
baseline, the speed that crosses the most courses without tipping, the
fastest among equals. The table goes to :data:`RESULT` (``sim/sixtrack/tune.json``,
kept with the code: :mod:`sim.sixtrack.run` drives the baselines at its chosen
speeds, and the report prints its table).
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

#: The tune's result, read by the runs and the report; rewritten by ``roughgen sim sixtrack-tune``.
RESULT = Path(__file__).resolve().parent / "tune.json"
GRID = (0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.75, 0.8)
BASELINES = ("decoupled", "manual")


def _one(course: str, controller: str, speed: float) -> dict:
    from sim.sixtrack.run import run, scenario

    metrics, _ = run(scenario(course), controller, speed=speed)
    return metrics


def choose(table: dict[str, dict[str, dict]]) -> float | None:
    """The speed crossing the most courses (the fastest among equals); ``None`` if none crosses any."""
    score = {float(v): sum(m["crossed"] for m in by_course.values()) for v, by_course in table.items()}
    best = max(score.values(), default=0)
    return None if best == 0 else max(v for v, n in score.items() if n == best)


def tune(
    courses: list[str] | None = None, jobs: int = 2, out: Path | None = None, grid: tuple[float, ...] = GRID
) -> dict:
    from sim.sixtrack.scenarios import SCENARIOS

    courses = courses or list(SCENARIOS)
    work = [(course, c, v) for c in BASELINES for v in grid for course in courses]
    table: dict[str, dict[str, dict[str, dict]]] = {c: {f"{v:g}": {} for v in grid} for c in BASELINES}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_one, *w): w for w in work}
        for done, fut in enumerate(as_completed(futures), 1):
            course, controller, speed = futures[fut]
            m = fut.result()
            table[controller][f"{speed:g}"][course] = {
                k: m[k] for k in ("crossed", "tipped", "time_s", "mean_com_err_m", "max_slip_norm_m")
            }
            print(
                f"[{done}/{len(work)}] {controller} at {speed:g} m/s on {course}: "
                f"{'crossed' if m['crossed'] else 'did not cross'} ({m['time_s']:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    result = {
        "courses": courses,
        "grid": list(grid),
        "rule": "most courses crossed without tipping, then the fastest",
        "runs": table,
        "chosen_speed": {c: choose(table[c]) for c in BASELINES},
    }
    path = out or RESULT
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(path)
    return result


def chosen_speeds(path: Path = RESULT) -> dict[str, float]:
    """The baseline speeds of the last tune, by baseline; a clear error if there is none."""
    try:
        chosen = json.loads(path.read_text())["chosen_speed"]
    except (OSError, ValueError, KeyError) as exc:
        raise RuntimeError(f"{path}: no baseline tune result ({exc}); run `roughgen sim sixtrack-tune`") from exc
    missing = [c for c in BASELINES if not isinstance(chosen.get(c), (int, float))]
    if missing:
        raise RuntimeError(f"{path}: no speed chosen for {', '.join(missing)}; run `roughgen sim sixtrack-tune`")
    return {c: float(chosen[c]) for c in BASELINES}
