"""The six-track's sweep rows (:mod:`sim.sweep`): a course driven by one controller at one speed, the
plan's flat-ground speed for the unified controller, the cruise speed for the baselines."""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

from runtime.loader import Library
from sim.sixtrack.run import CONTROLLERS, load_library, run, scenario

#: The controllers that follow the plan's speed (the others cruise at their own).
PLANNED = ("unified", "unified-noslip")


@cache
def _library() -> Library:
    return load_library()


def row(name: str, params: dict, seed: int) -> dict:
    """One run: ``params`` ``course``, ``controller`` and ``speed_mps``. The unified controller's plan
    runs at ``speed_mps`` on flat ground (and at most that near obstacles); a baseline cruises at it.
    The simulation is deterministic: ``seed`` is not used."""
    if name != "speed":
        raise ValueError(f"the six-track sweeps scenario 'speed', not '{name}'")
    controller, v = str(params["controller"]), float(params["speed_mps"])
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller '{controller}' (known: {', '.join(CONTROLLERS)})")
    scn = scenario(str(params["course"]))
    if controller in PLANNED:
        cfg = dataclasses.replace(scn.plan, v_flat=v, v_obstacle=min(scn.plan.v_obstacle, v))
        metrics, _ = run(dataclasses.replace(scn, plan=cfg), controller, _library())
    else:
        metrics, _ = run(scn, controller, _library(), speed=v)
    return metrics


def maps(rows: list[dict], folder: Path) -> list[Path]:
    """``speed.png``: per course, crossing time against mean CoM error (top) and max slip norm
    (bottom), one front per controller over its speeds; runs that did not cross are hollow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    courses = list(dict.fromkeys(r["course"] for r in rows))
    fig, axes = plt.subplots(2, len(courses), figsize=(3.2 * len(courses), 6), squeeze=False, constrained_layout=True)
    for j, course in enumerate(courses):
        for controller in dict.fromkeys(r["controller"] for r in rows):
            mine = sorted(
                (r for r in rows if r["course"] == course and r["controller"] == controller and r["error"] is None),
                key=lambda r: r["speed_mps"],
            )
            for i, metric in enumerate(("mean_com_err_m", "max_slip_norm_m")):
                ax = axes[i][j]
                (line,) = ax.plot([r["time_s"] for r in mine], [r[metric] for r in mine], "-", label=controller)
                for r in mine:
                    face = line.get_color() if r["crossed"] and not r["tipped"] else "none"
                    ax.plot(r["time_s"], r[metric], "o", color=line.get_color(), mfc=face)
        axes[0][j].set_title(course)
        axes[1][j].set_xlabel("time s")
    axes[0][0].set_ylabel("mean CoM error m")
    axes[1][0].set_ylabel("max slip norm m")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("speed against accuracy: each controller over its speeds (hollow: did not cross)")
    path = folder / "speed.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]
