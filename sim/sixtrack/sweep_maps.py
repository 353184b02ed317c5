"""The six-track's sweep maps (:mod:`sim.sweep`): speed-accuracy fronts, and where a step is climbed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.sixtrack.report import course_bounds


def maps(scenario: str, rows: list[dict], folder: Path) -> list[Path]:
    """The map of the sweep's scenario: ``step.png`` for ``step``, ``speed.png`` for ``speed``."""
    return [_step_map(rows, folder) if scenario == "step" else _speed_map(rows, folder)]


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
    bounds = course_bounds()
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
        if course in bounds:
            for ax in axes[:, j]:
                ax.axvline(bounds[course][0], color="grey", ls="--", lw=1)
        axes[0][j].set_title(f"{course} (bound {bounds[course][0]:.1f} s)" if course in bounds else course)
        axes[1][j].set_xlabel("time s")
    axes[0][0].set_ylabel("mean CoM error m")
    axes[1][0].set_ylabel("max slip norm m")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(
        "speed against accuracy: each controller over its speeds (hollow: did not cross; dashed: the course's "
        "time bound at the belt speed limit)"
    )
    path = folder / "speed.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
