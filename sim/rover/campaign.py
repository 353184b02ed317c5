"""Run rover scenarios for several controller variants and write their outputs.

Each run writes ``out/rover-<scenario>/<variant>/`` with ``metrics.json`` and ``log.npz``
(atomically, like every campaign). Once a scenario's variants are done, ``figures.png`` beside them
compares them along the curvilinear abscissa, like the paper's Figures 9-14: lateral error, the
cornering stiffness estimates, the contact-force LLT and the speed.
"""

from __future__ import annotations

import json
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from base import paths
from base.errors import UnknownNameError
from base.say import say
from sim.campaign import Campaign, atomic_dir, merge_summary
from sim.rover.run import VARIANTS, load_library, run
from sim.rover.scenarios import NAMES, SCENARIOS, TRAVERSE
from sim.rover.traverse import plot_traverse, run_traverse

PREFIX = "rover-"


def _save(path: Path, arrays: dict[str, Any]) -> None:
    np.savez_compressed(path, **arrays)


def run_one(scenario: str, variant: str, out_root: Path) -> dict:

    lib = load_library()
    with atomic_dir(out_root / f"{PREFIX}{scenario}" / variant) as tmp:
        t0 = time.perf_counter()
        if scenario == TRAVERSE:
            metrics, logs = run_traverse(variant, lib, progress=say)
            for name, log in logs.items():
                _save(tmp / f"log_{name}.npz", log.arrays())
            plot_traverse(metrics, logs, f"rover-traverse, {variant}", tmp / "traverse.png")
        else:
            metrics, log = run(SCENARIOS[scenario], variant, lib, progress=say)
            _save(tmp / "log.npz", log.arrays())
        metrics["wall_s"] = round(time.perf_counter() - t0, 2)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    if scenario == TRAVERSE:
        say(
            f"traverse/{variant}: chose {metrics['chosen_path']}; fastest driven within the limit: "
            f"{metrics['fastest_within_limit_driven']} ({metrics['wall_s']:.0f} s wall)"
        )
        return metrics
    verdict = "ROLLED OVER" if metrics["rollover"] else ("done" if metrics["crossed"] else "did not finish")
    say(
        f"{scenario}/{variant}: {verdict} in {metrics['time_s']:.1f} s, max |lateral error| "
        f"{metrics['max_abs_lat_err_m']:.3f} m, max |LLT| {metrics['max_abs_llt']:.2f} ({metrics['wall_s']:.0f} s wall)"
    )
    return metrics


def campaign(scenarios: list[str], variants: list[str], out_root: Path | None = None) -> Campaign:
    """Every (scenario, variant) pair, checked and with the library built, ready for :func:`run_campaigns`;
    its result is the metrics by scenario and variant, and each circle scenario gets its figure."""

    for s in scenarios:
        if s not in NAMES:
            raise UnknownNameError(f"unknown rover scenario '{s}' (known: {', '.join(NAMES)})")
    for v in variants:
        if v not in VARIANTS:
            raise UnknownNameError(f"unknown variant '{v}' (known: {', '.join(VARIANTS)})")
    load_library()  # build once, before the workers start
    root = out_root or paths.out_dir()

    def finish(results: dict[str, dict[str, dict]]) -> dict[str, dict[str, dict]]:
        for s in scenarios:
            folder = root / f"{PREFIX}{s}"
            merge_summary(folder, results.get(s, {}))
            if s != TRAVERSE:  # traverse runs draw their own figure
                figures(folder, s)
        return {s: results.get(s, {}) for s in scenarios}

    return Campaign(
        "rover",
        partial(run_one, out_root=root),
        [(s, v) for s in scenarios for v in variants],
        cost=lambda s, _v: float(s == TRAVERSE),  # a traverse run drives several paths: about twice a circle run
        finish=finish,
    )


def figures(folder: Path, scenario: str) -> None:
    """Variants side by side along the path: the paper's Figures 9-14 in one sheet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    logs = {d.name: np.load(d / "log.npz") for d in sorted(folder.iterdir()) if (d / "log.npz").is_file()}
    if not logs:
        return
    fig, ax = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    for name, log in logs.items():
        s = log["s"]
        ax[0].plot(s, log["lat_err"], label=name)
        ax[1].plot(s, log["c_est"][:, 0] / 1e3, label=f"{name} C_F")
        ax[1].plot(s, log["c_est"][:, 1] / 1e3, "--", label=f"{name} C_R")
        ax[2].plot(s, log["llt_contact"], label=name)
        ax[3].plot(s, log["speed"], label=name)
    metrics = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").is_file() else {}
    limit = next((m["llt_limit"] for m in metrics.values()), None)
    if limit is not None:
        for sign in (1, -1):
            ax[2].axhline(sign * limit, color="k", lw=0.8, ls=":")
    first = next(iter(logs.values()))
    grass = first["surface"] == "grass"
    for a in ax:
        if grass.any():
            a.axvspan(float(first["s"][grass][0]), float(first["s"][-1]), color="g", alpha=0.07)
        a.grid(alpha=0.3)
    ax[0].set_ylabel("lateral error [m]")
    ax[1].set_ylabel("cornering stiffness\nestimate [kN/rad]")
    ax[2].set_ylabel("LLT (contact forces)")
    ax[3].set_ylabel("speed [m/s]")
    ax[3].set_xlabel("curvilinear abscissa [m] (green: wet grass)")
    ax[0].legend(fontsize=8)
    ax[1].legend(fontsize=7, ncol=3)
    fig.suptitle(f"rover-{scenario}")
    fig.tight_layout()
    fig.savefig(folder / "figures.png", dpi=90)
    plt.close(fig)
