"""The biped's sweep rows (:mod:`sim.sweep`): the 5-step walk with a 0.1 s push on the torso of a
given magnitude and direction, in the middle of a single or a double support."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np

from sim.biped.control import WBCController
from sim.biped.dcm import Gait
from sim.biped.run import Scenario, run

#: Pushes start after the walk's first step has begun (the initial double support is not a gait's).
AFTER_S = 1.2
PUSH_S = 0.1


def push_start(gait: Gait, phase: str, push_s: float = PUSH_S, after: float = AFTER_S) -> float:
    """When a ``push_s`` push centred in the first ``phase`` ("single" or "double" support) of a step
    after ``after`` starts: steps are a single support then a double support, after the initial one."""
    if phase not in ("single", "double"):
        raise ValueError(f"phase must be 'single' or 'double', not '{phase}'")
    for k in range(gait.steps):
        ss = gait.t_start + k * gait.period
        mid = ss + gait.t_ss / 2 if phase == "single" else ss + gait.t_ss + gait.t_ds / 2
        if mid - push_s / 2 >= after:
            return mid - push_s / 2
    raise ValueError(f"no {phase} support after {after} s in a {gait.steps}-step walk")


@cache
def _controller() -> WBCController:
    return WBCController()


def row(scenario: str, params: dict, seed: int) -> dict:
    """One walk: ``params`` ``push_n`` (N), ``direction_deg`` (from forward towards the left) and
    ``phase`` (single or double support). The simulation is deterministic: ``seed`` is not used."""
    if scenario != "walk-push":
        raise ValueError(f"the biped sweeps scenario 'walk-push', not '{scenario}'")
    gait = Gait()
    sc = Scenario(
        "walk-push",
        push_n=float(params["push_n"]),
        push_t=push_start(gait, str(params.get("phase", "single"))),
        push_s=PUSH_S,
        push_dir_deg=float(params.get("direction_deg", 0.0)),
        gait=gait,
    )
    metrics, _ = run(sc, _controller())
    metrics["survived"] = bool(not metrics["fell"] and metrics["steps_completed"] == metrics["steps_planned"])
    metrics["impulse_ns"] = float(params["push_n"]) * PUSH_S
    return metrics


def maps(rows: list[dict], folder: Path) -> list[Path]:
    """``push.png``: per direction and phase, the largest impulse the walk survived (all five steps,
    no fall), on a polar plot, with the nominal 30 N x 0.1 s push."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.5, 6))
    ax = fig.add_subplot(projection="polar")
    for phase, colour in (("single", "tab:blue"), ("double", "tab:orange")):
        dirs = sorted({r["direction_deg"] for r in rows if r["phase"] == phase})
        best = []
        for d in dirs:
            ok = [r["impulse_ns"] for r in rows if r["phase"] == phase and r["direction_deg"] == d and r["survived"]]
            best.append(max(ok) if ok else 0.0)
        if dirs:
            theta = np.radians([*dirs, dirs[0]])
            ax.plot(theta, [*best, best[0]], "o-", color=colour, label=f"{phase} support")
    ax.plot(np.linspace(0, 2 * math.pi, 100), np.full(100, 3.0), "k--", label="nominal 30 N x 0.1 s")
    ax.set_theta_zero_location("N")  # type: ignore[attr-defined]  # forward up, left to the left
    ax.set_title("largest torso impulse survived [N s], by direction (forward up)")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.12))
    path = folder / "push.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
