"""The rover's sweep maps (:mod:`sim.sweep`): max LLT, lift-off and rollover over speed x grip."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def maps(scenario: str, rows: list[dict], folder: Path) -> list[Path]:
    """``rollover.png``: max |LLT| over desired speed x grass grip, limiter on beside off; a wheel that
    lifted is ringed, a rollover crossed, and the region where neither happened outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = sorted({r["v_des_mps"] for r in rows})
    grips = sorted({r["grass_mu"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True, constrained_layout=True)
    image = None
    for ax, limiter in zip(axes, ("on", "off"), strict=True):
        llt = np.full((len(grips), len(speeds)), np.nan)
        safe = np.zeros_like(llt)
        marks = []
        for r in rows:
            if r["limiter"] == limiter and r["error"] is None:
                i, j = grips.index(r["grass_mu"]), speeds.index(r["v_des_mps"])
                llt[i, j] = r["max_abs_llt"]
                safe[i, j] = not (r["rollover"] or r["wheel_liftoff_s"] > 0)
                if r["rollover"]:
                    marks.append((j, i, "x"))
                elif r["wheel_liftoff_s"] > 0:
                    marks.append((j, i, "o"))
        image = ax.imshow(llt, origin="lower", cmap="magma_r", vmin=0.0, vmax=1.0, aspect="auto")
        for j, i, m in marks:
            ax.plot(j, i, m, mfc="none", color="deepskyblue", ms=12, mew=2, zorder=3)
        if 0 < safe.sum() < safe.size:
            ax.contour(safe, levels=[0.5], colors="lime", linewidths=2)
        ax.set_xticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        ax.set_yticks(range(len(grips)), [f"{m:g}" for m in grips])
        ax.set_xlabel("desired speed [m/s]")
        ax.set_title(f"LLT limiter {limiter}: {int(safe.sum())}/{safe.size} runs with every wheel down")
    axes[0].set_ylabel("grass grip mu")
    assert image is not None
    fig.colorbar(image, ax=axes, label="max |LLT|")
    fig.suptitle("The two circles (o: a wheel lifted, x: rolled over, green: the safe region's edge)")
    path = folder / "rollover.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
