"""The six-track's sweep rows (:mod:`sim.sweep`): a course driven by one controller at one speed, the
plan's flat-ground speed for the unified controller, the cruise speed for the baselines."""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import numpy as np

from runtime.loader import Library
from sim.sixtrack.run import CONTROLLERS, load_library, run, scenario
from sim.sixtrack.scenarios import Scenario
from sim.terrain import Terrain, block

#: The controllers that follow the plan's speed (the others cruise at their own).
PLANNED = ("unified", "unified-noslip")


@cache
def _library() -> Library:
    return load_library()


def step(height: float) -> Scenario:
    """One step across the route, ``height`` high, 2 m long and 4 m wide, then flat ground again."""
    return Scenario(
        name="step",
        doc=f"a {height:g} m step, 2 m long, across the route",
        terrain=Terrain((block(5.6, 0.0, 2.0, 4.0, height),), (-4.0, 14.0, -4.0, 4.0)),
        waypoints=np.array([[0.0, 0.0], [11.0, 0.0]]),
        start=(0.0, 0.0, 0.0),
    )


def row(name: str, params: dict, seed: int) -> dict:
    """One run. Scenario ``speed``: ``params`` ``course``, ``controller`` and ``speed_mps``; the unified
    controller's plan runs at ``speed_mps`` on flat ground (and at most that near obstacles), a baseline
    cruises at it. Scenario ``step``: the unified controller over a step ``step_m`` high with belts of
    grip ``belt_mu`` (friction along the belt). The simulation is deterministic: ``seed`` is not used."""
    if name == "step":
        metrics, _ = run(step(float(params["step_m"])), "unified", _library(), grip=float(params["belt_mu"]))
        return metrics
    if name != "speed":
        raise ValueError(f"the six-track sweeps scenario 'speed' or 'step', not '{name}'")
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
    """The map of whichever sweep ``rows`` are from (``speed.png`` or ``step.png``)."""
    if rows and "step_m" in rows[0]:
        return [_step_map(rows, folder)]
    return [_speed_map(rows, folder)]


def _step_map(rows: list[dict], folder: Path) -> Path:
    """``step.png``: step height x belt grip, the max slip norm where the machine crossed (its time
    is the plan's), a cross where it did not (a tip ringed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    heights = sorted({r["step_m"] for r in rows})
    grips = sorted({r["belt_mu"] for r in rows})
    slip = np.full((len(grips), len(heights)), np.nan)
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for r in rows:
        i, j = grips.index(r["belt_mu"]), heights.index(r["step_m"])
        if r["error"] is None and r["crossed"] and not r["tipped"]:
            slip[i, j] = r["max_slip_norm_m"]
        else:
            ax.plot(j, i, "o" if r.get("tipped") else "x", mfc="none", color="crimson", ms=12, mew=2, zorder=3)
    image = ax.imshow(slip, origin="lower", cmap="viridis", aspect="auto")
    fig.colorbar(image, ax=ax, label="max slip norm m (crossed)")
    ax.set_xticks(range(len(heights)), [f"{h:g}" for h in heights])
    ax.set_yticks(range(len(grips)), [f"{m:g}" for m in grips])
    ax.set_xlabel("step height m")
    ax.set_ylabel("belt grip mu (along the belt)")
    ax.set_title("unified controller over one step (x: did not cross, o: tipped)")
    path = folder / "step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _speed_map(rows: list[dict], folder: Path) -> Path:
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
    return path
