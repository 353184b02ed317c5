"""The biped's sweep maps (:mod:`sim.sweep`): the largest push survived per direction and phase."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def maps(scenario: str, rows: list[dict], folder: Path) -> list[Path]:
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
