"""The traversability scenario: every candidate path of :mod:`sim.rover.traversability` planned, then
driven in closed loop at its planned speed profile, and compared with the plan."""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import numpy as np

from models.rover.params import load_params
from runtime.loader import Library
from sim.rover.run import Scenario, run
from sim.rover.traversability import LLT_LIMIT, V_DES, candidates, hill_grid, predict
from sim.rover.vehicle import ASPHALT, Ground
from sim.terrain import Terrain


def run_traverse(variant: str, lib: Library, progress: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """Plan every candidate, drive every candidate at its planned profile, and compare.

    Returns the metrics (``chosen_path``, ``candidates`` and the check that the choice is the fastest
    of the candidates driven within the limit) and the per-candidate logs.
    """
    p = load_params()
    grid = hill_grid()
    terrain = Terrain((), (-10.0, 60.0, -25.0, 25.0), floor=float(grid.z.min()) - 0.5)
    rows, logs, driven = [], {}, {}
    plans = {name: predict(path, grid, p, V_DES, LLT_LIMIT, p.brake_decel) for name, path in candidates().items()}
    safe = {n: pr for n, pr in plans.items() if pr.safe}
    chosen = min(safe, key=lambda n: safe[n].time_s) if safe else None
    for name, path in candidates().items():
        plan = plans[name]
        scn = Scenario(
            f"traverse-{name}", f"candidate {name}", path, Ground(ASPHALT), V_DES, LLT_LIMIT,
            skip_m=5.0, terrain=terrain, grid=grid, v_profile=plan.v,
        )  # fmt: skip
        metrics, log = run(scn, variant, lib, progress=progress)
        logs[name], driven[name] = log, metrics
        rows.append(
            {
                "id": name,
                "length_m": path.length,
                "predicted_time_s": plan.time_s,
                "predicted_max_abs_llt": plan.max_abs_llt,
                "predicted_safe": plan.safe,
                "driven_time_s": metrics["time_s"],
                "driven_max_abs_llt": metrics["max_abs_llt"],
                "driven_finished": metrics["crossed"],
                "driven_max_abs_lat_err_m": metrics["max_abs_lat_err_m"],
                "driven_within_limit": bool(metrics["crossed"] and metrics["max_abs_llt"] <= LLT_LIMIT),
            }
        )
    driven_ok = [r for r in rows if r["driven_within_limit"]]
    fastest_driven = min(driven_ok, key=lambda r: r["driven_time_s"])["id"] if driven_ok else None
    # the run's headline figures are those of the chosen path's drive
    keys = ("max_abs_lat_err_m", "rms_lat_err_m", "max_abs_llt", "wheel_liftoff_s", "time_s", "cf_est", "cr_est")
    headline = {k: driven[chosen][k] for k in keys} if chosen else {k: None for k in keys}
    return headline | {
        "llt_limit": LLT_LIMIT,
        "v_des": V_DES,
        "chosen_path": chosen,
        "fastest_within_limit_driven": fastest_driven,
        "choice_confirmed": chosen is not None and chosen == fastest_driven,
        "candidates": rows,
        "crossed": all(r["driven_finished"] for r in rows),
        "rollover": any(m["rollover"] for m in driven.values()),
    }, logs


def plot_traverse(metrics: dict, logs: dict, title: str, path_png: pathlib.Path) -> None:
    """Top view of the height map with the candidates, and each one's driven LLT along its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = hill_grid()
    paths = candidates()
    fig, ax = plt.subplots(2, 1, figsize=(9, 8))
    nx, ny = grid.z.shape
    extent = (grid.x0, grid.x0 + (nx - 1) * grid.dx, grid.y0, grid.y0 + (ny - 1) * grid.dx)
    im = ax[0].imshow(grid.z.T, origin="lower", extent=extent, cmap="terrain", aspect="equal")
    fig.colorbar(im, ax=ax[0], label="height [m]")
    rows = {r["id"]: r for r in metrics["candidates"]}
    for name, path in paths.items():
        r = rows[name]
        tag = " (chosen)" if name == metrics["chosen_path"] else ""
        label = f"{name}{tag}: predicted {r['predicted_time_s']:.1f} s, driven {r['driven_time_s']:.1f} s"
        ax[0].plot(path.xy[:, 0], path.xy[:, 1], lw=2.5 if tag else 1.2, label=label)
        log = logs[name]
        ax[1].plot(np.asarray(log.s), np.asarray(log.llt_contact), label=f"{name}: max {r['driven_max_abs_llt']:.2f}")
    ax[0].set_xlim(-2, 52)
    ax[0].set_ylim(-12, 16)
    ax[0].legend(fontsize=8, loc="upper left")
    for sign in (1, -1):
        ax[1].axhline(sign * metrics["llt_limit"], color="k", ls=":", lw=0.8)
    ax[1].set_xlabel("curvilinear abscissa [m]")
    ax[1].set_ylabel("LLT (contact forces)")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path_png, dpi=90)
    plt.close(fig)
