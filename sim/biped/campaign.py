"""Biped scenarios: ``roughgen sim biped-<name>`` writes ``out/biped-<name>/`` (metrics, log, figures).

``push-max`` bisects the push force (along +x on the torso for 0.1 s at t = 1.5 s) between one that the
walk recovers from and one that makes it fall. Every trial is the whole walk: a push can be survived
for seconds and still end in a fall two steps later (232 N did), so recovered means all five steps.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from base import paths
from base.errors import UnknownNameError
from base.owned import staged_file
from base.say import say
from runtime.host import host_library
from sim.biped.control import WBCController
from sim.biped.run import DT, SETTLE_S, Scenario, run
from sim.campaign import Campaign, atomic_dir, merge_summary

PREFIX = "biped-"
PUSH_MAX = "push-max"
PUSH_BRACKET = (30.0, 400.0)  # N: recovered (the push scenario), and beyond any plausible recovery
PUSH_ROUNDS = 6


def scenarios() -> dict:

    return {
        "walk": Scenario("walk"),
        "walk-position": Scenario("walk-position", control="position"),
        "mass-plus-2kg": Scenario("mass-plus-2kg", extra_mass=2.0),
        "com-offset": Scenario("com-offset", com_ahead=0.04),
        "push": Scenario("push", push_n=30.0),
    }


NAMES = ("walk", "walk-position", "mass-plus-2kg", "com-offset", "push", PUSH_MAX)


def _walked(m: dict) -> bool:
    return not m["fell"] and m["steps_completed"] == m["steps_planned"]


def run_one(name: str, _variant: str, out_root: Path) -> dict:

    ctl = WBCController()
    folder = out_root / f"{PREFIX}{name}"
    with atomic_dir(folder) as tmp:
        t0 = time.perf_counter()
        if name == PUSH_MAX:
            base = scenarios()["push"]
            lo, hi = PUSH_BRACKET
            trials = []
            best = None
            for _ in range(PUSH_ROUNDS):  # every trial is the whole walk (a fall ends it early)
                f = 0.5 * (lo + hi)
                m, log = run(replace(base, name=PUSH_MAX, push_n=f), ctl, tmp)
                trials.append({"push_n": f, "fell": m["fell"], "steps_completed": m["steps_completed"]})
                say(f"biped push-max: {f:.0f} N {'recovered' if _walked(m) else 'fell'}")
                if _walked(m):
                    lo, best = f, (m, log)
                else:
                    hi = f
            if best is None:  # nothing above the bracket's low end: run that one for the record
                best = run(replace(base, name=PUSH_MAX, push_n=lo), ctl, tmp)
            metrics, log = best
            metrics = {
                **metrics,
                "max_push_n": lo if _walked(metrics) else None,
                "first_fall_n": hi,
                "trials": trials,
            }
        else:
            metrics, log = run(scenarios()[name], ctl, tmp)
        arrays: dict[str, Any] = log.arrays()
        np.savez_compressed(tmp / "log.npz", **arrays)
        metrics["wall_s"] = round(time.perf_counter() - t0, 2)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
        figures(tmp, metrics, log.arrays())
    verdict = "FELL" if metrics["fell"] else f"{metrics['steps_completed']}/{metrics['steps_planned']} steps"
    say(
        f"biped {name}: {verdict}, DCM error rms {metrics['rms_dcm_err_m'] * 1000:.1f} mm, peak foot force "
        f"{metrics['peak_foot_force_n']:.0f} N ({metrics['wall_s']:.0f} s wall)"
    )
    return metrics


def campaign(names: list[str], out_root: Path | None = None) -> Campaign:
    """The named scenarios, checked and with the library built, ready for :func:`run_campaigns`; its
    result is the metrics by scenario (and the force against position comparison when both walks ran)."""

    for n in names:
        if n not in NAMES:
            raise UnknownNameError(f"unknown biped scenario '{n}' (known: {', '.join(NAMES)})")
    host_library("biped")  # build once, before the workers start
    root = out_root or paths.out_dir()

    def finish(results: dict[str, dict[str, dict]]) -> dict[str, dict]:
        flat = {n: results[n]["wbc"] for n in names}
        merge_summary(root / "biped", flat)
        if "walk" in flat and "walk-position" in flat:
            compare_force_position(root)
        return flat

    # push-max walks up to seven times, every other scenario once
    return Campaign(
        "biped",
        partial(run_one, out_root=root),
        [(n, "wbc") for n in names],
        cost=lambda n, _v: float(n == PUSH_MAX),
        finish=finish,
    )


def figures(folder: Path, m: dict, a: dict[str, np.ndarray]) -> None:
    """Joint angles planned vs actual, DCM / VRP / CoP, foot forces (the paper's Figures 4-10)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = a["t"]
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    for j, name in ((2, "hip pitch"), (3, "knee"), (4, "ankle pitch")):
        (line,) = ax[0, 0].plot(t, a["q"][:, 7 + j], label=f"left {name}")
        ax[0, 0].plot(t, a["q_ref"][:, j], "--", color=line.get_color(), lw=0.8)
    ax[0, 0].set(title="joint angles (dashed: planned)", xlabel="t [s]", ylabel="rad")
    ax[0, 0].legend(fontsize=7)
    for k, axis in enumerate("xy"):
        (line,) = ax[0, 1].plot(t, a["dcm"][:, k], label=f"DCM {axis}")
        ax[0, 1].plot(t, a["dcm_ref"][:, k], "--", color=line.get_color(), lw=0.8)
        ax[0, 1].plot(t, a["cop"][:, k], ":", lw=0.6, label=f"CoP {axis}")
        ax[0, 1].plot(t, a["vrp_ref"][:, k], lw=0.6, alpha=0.6, label=f"VRP ref {axis}")
    ax[0, 1].set(title="capture point (dashed: planned), CoP, VRP", xlabel="t [s]", ylabel="m")
    ax[0, 1].legend(fontsize=7, ncol=2)
    ax[1, 0].plot(t, a["foot_fz"][:, 0], label="left")
    ax[1, 0].plot(t, a["foot_fz"][:, 1], label="right")
    ax[1, 0].set(title="vertical foot forces", xlabel="t [s]", ylabel="N")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(a["cop"][:, 0], a["cop"][:, 1], lw=0.6, label="CoP")
    ax[1, 1].plot(a["dcm"][:, 0], a["dcm"][:, 1], lw=0.8, label="DCM")
    feet = a["feet"]
    ax[1, 1].plot(feet[::200, 0, 0], feet[::200, 0, 1], "g.", ms=3, label="left ankle")
    ax[1, 1].plot(feet[::200, 1, 0], feet[::200, 1, 1], "r.", ms=3, label="right ankle")
    ax[1, 1].set(title="top view", xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax[1, 1].legend(fontsize=7)
    push = f", push {m['push_n']:.0f} N" if m["push_n"] else ""
    fig.suptitle(f"biped {m['scenario']} ({m['control']} control){push}")
    fig.tight_layout()
    fig.savefig(folder / "figures.png", dpi=90)
    plt.close(fig)


def compare_force_position(root: Path) -> None:
    """Foot forces and CoP of the torque-controlled and the position-controlled walk, same plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, style in (("walk", "-"), ("walk-position", "--")):
        a = np.load(root / f"{PREFIX}{name}" / "log.npz")
        keep = a["t"] >= SETTLE_S  # after the drop onto the soles at t = 0
        ax[0].plot(a["t"][keep], a["foot_fz"][keep].sum(axis=1), style, lw=0.8, label=name)
        ax[1].plot(a["t"][keep], a["cop"][keep, 1], style, lw=0.8, label=name)
    ax[0].set(ylabel="total vertical force [N]", title=f"force vs position control (from t = {SETTLE_S} s)")
    ax[1].set(ylabel="CoP y [m]", xlabel="t [s]")
    ax[0].legend()
    fig.tight_layout()
    # beside the summary: the scenarios' own folders hold only what their run wrote and marked, so
    # the next run may replace them
    with staged_file(root / "biped" / "force_vs_position.png") as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)


def walk_ticks(n: int, first: int = round(SETTLE_S / DT)) -> list[dict[str, np.ndarray]]:
    """The WBC tick's inputs (``q``, ``v``, ``ref``, ``tau_prev``) of ``n`` consecutive ticks of the flat
    walk from tick ``first`` (by default the end of the drop onto the soles: the first step's single
    support and touch-down then lie in the first 400)."""
    _, log = run(scenarios()["walk"], WBCController(), t_max=(first + n) * DT)
    if len(log.inputs) < first + n:
        raise RuntimeError(f"the walk ended after {len(log.inputs)} ticks, before the {first + n} to replay")
    return [{k: np.array(x, dtype=float) for k, x in tick.items()} for tick in log.inputs[first : first + n]]
