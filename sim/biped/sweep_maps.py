"""The biped's sweep maps (:mod:`sim.sweep`): per direction, phase and stepping, the pushes survived."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.owned import write_file
from sim.biped.dcm import Gait
from sim.biped.robot import total_mass
from sim.biped.sweep import STAND_STEPPING, STEPPING

#: The nominal push scenario's impulse (30 N for 0.1 s) [N s].
NOMINAL_NS = 3.0
#: The impulse per kg of the robot that every direction should survive with the step adjuster [N s/kg].
TARGET_NS_PER_KG = 0.3
#: Standing: the push whose recovery steps the table counts [N s].
STAND_PROBE_NS = 15.0


@dataclass(frozen=True)
class Anchor:
    """A published push survived by a walking controller that adapts its steps (simulation)."""

    work: str
    robot: str
    mass_kg: float
    force_n: float
    duration_s: float
    controller: str
    source: str

    @property
    def impulse_ns(self) -> float:
        return self.force_n * self.duration_s


#: The figures we could read in the works themselves; each is the largest push the work reports.
ANCHORS = (
    Anchor(
        "Shafiee et al., Humanoids 2019",
        "iCub",
        33.0,
        150.0,
        0.05,
        "DCM step position and timing adapted online, walking at 0.28 m/s",
        "arXiv:1909.10403, abstract",
    ),
    Anchor(
        "Kim, Lee and Sentis, 2017",
        "Valkyrie",
        135.9,
        520.0,
        0.1,
        "learned step location and timing, whole-body controller; pushes from several directions",
        "arXiv:1708.02205v1",
    ),
)


def anchors_table(rows: list[dict], mass: float) -> list[str]:
    """Markdown: the anchors' pushes per kg beside ours with the adjuster (least and most over the
    directions and phases, of "every push up to")."""
    adjusted = [r for r in rows if _value(r, "stepping") == "adjusted"]
    cells = {(r["phase"], r["direction_deg"]) for r in adjusted}
    ours = [held(adjusted, d, phase)[0] for phase, d in sorted(cells)]
    lines = [
        "Published pushes survived with adapted steps (simulation), per kg, beside ours:",
        "",
        "| work | robot | mass [kg] | push | [N s] | [N s/kg] | controller | source |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for a in ANCHORS:
        lines.append(
            f"| {a.work} | {a.robot} | {a.mass_kg:g} | {a.force_n:g} N x {a.duration_s:g} s | {a.impulse_ns:g} "
            f"| {a.impulse_ns / a.mass_kg:.2f} | {a.controller} | {a.source} |"
        )
    if ours:
        lines.append(
            f"| this sweep | biped | {mass:.1f} | 0.1 s on the torso | {min(ours):g}-{max(ours):g} "
            f"| {min(ours) / mass:.2f}-{max(ours) / mass:.2f} | the step adjuster (every push up to, over directions "
            "and phases) | `push.md` above |"
        )
    return lines


def _value(row: dict, key: str):
    """``row[key]``; a row of a sweep without a ``stepping`` parameter kept the plan's steps."""
    return row.get(key, "fixed" if key == "stepping" else None)


def held(
    rows: list[dict], direction: float, phase: str | None = None, stepping: str | None = None
) -> tuple[float, float]:
    """(every push up to this impulse survived, the largest impulse survived) [N s] for the rows of
    one direction (and ``phase`` and ``stepping``, when given); 0 where the smallest push already fell."""
    want = {"direction_deg": direction, "phase": phase, "stepping": stepping}
    cell = sorted(
        (r for r in rows if all(v is None or _value(r, k) == v for k, v in want.items())),
        key=lambda r: r["impulse_ns"],
    )
    upto = 0.0
    for r in cell:
        if not r["survived"]:
            break
        upto = r["impulse_ns"]
    best = max((r["impulse_ns"] for r in cell if r["survived"]), default=0.0)
    return upto, best


def table(rows: list[dict], mass: float) -> list[str]:
    """Markdown: per phase and direction, the impulses held with the plan's steps and with the
    adjuster's, per kg, and the ratio of the largest survived."""
    dirs = sorted({r["direction_deg"] for r in rows})
    steppings = [s for s in STEPPING if any(_value(r, "stepping") == s for r in rows)]
    top = max((r["impulse_ns"] for r in rows), default=0.0)
    lines = [
        f"Every push up to (largest survived) [N s], a 0.1 s push on the torso of the {mass:.1f} kg robot, pushes up "
        f"to {top:g} N s; target with the adjuster {TARGET_NS_PER_KG:g} N s/kg = {TARGET_NS_PER_KG * mass:.1f} N s.",
        "",
        "| phase | direction [deg] | "
        + " | ".join(f"{s} [N s] | {s} [N s/kg]" for s in steppings)
        + " | largest, ratio |",
        "|---|---|" + "---|---|" * len(steppings) + "---|",
    ]
    for phase in ("single", "double"):
        for d in dirs:
            cells, bests = [], []
            for s in steppings:
                upto, best = held(rows, d, phase, s)
                cells.append(f"{upto:g} ({best:g}) | {upto / mass:.3f}")
                bests.append(best)
            ratio = f"{bests[-1] / bests[0]:.2f}" if len(bests) == 2 and bests[0] > 0 else "-"
            lines.append(f"| {phase} | {d:g} | " + " | ".join(cells) + f" | {ratio} |")
    return lines


def stand_table(rows: list[dict], mass: float) -> list[str]:
    """Markdown: standing still, per direction and stepping, the impulse every push up to which it
    stood through (and the largest), per kg, and the steps it took for the push nearest 15 N s."""
    dirs = sorted({r["direction_deg"] for r in rows})
    steppings = [s for s in STAND_STEPPING if any(_value(r, "stepping") == s for r in rows)]
    top = max((r["impulse_ns"] for r in rows), default=0.0)
    probe = min({r["impulse_ns"] for r in rows}, key=lambda x: abs(x - STAND_PROBE_NS), default=0.0)
    lines = [
        f"Standing still, a 0.1 s push on the torso of the {mass:.1f} kg robot, pushes up to {top:g} N s: every "
        f"push up to (largest survived) [N s] and per kg; steps: the steps taken at {probe:g} N s (x: fell). "
        "fixed: no step; adjusted: a recovery step once the DCM nears the support polygon's edge; eager: one "
        f"at any {Gait().recover_dcm * 100:g} cm deviation of the DCM.",
        "",
        "| direction [deg] | " + " | ".join(f"{s} [N s] | {s} [N s/kg] | {s} steps" for s in steppings) + " |",
        "|---|" + "---|---|---|" * len(steppings),
    ]
    for d in dirs:
        cells = []
        for s in steppings:
            upto, best = held(rows, d, stepping=s)
            at = [
                r for r in rows if r["direction_deg"] == d and _value(r, "stepping") == s and r["impulse_ns"] == probe
            ]
            steps = ", ".join(f"{r.get('steps_planned', 0)}" if r["survived"] else "x" for r in at) or "-"
            cells.append(f"{upto:g} ({best:g}) | {upto / mass:.3f} | {steps}")
        lines.append(f"| {d:g} | " + " | ".join(cells) + " |")
    return lines


#: each stepping's colour and line on the maps
STYLES = {"fixed": ("tab:blue", "o-"), "adjusted": ("tab:green", "s-"), "eager": ("tab:purple", "^-")}


def _polar(ax, dirs: list[float], upto: list[float], style: str, colour: str, label: str) -> None:
    """One closed curve of "every push up to" by direction on a polar panel (forward up, left left)."""
    theta = np.radians([*dirs, dirs[0]])
    ax.plot(theta, [*upto, upto[0]], style, color=colour, label=label)
    ax.set_theta_zero_location("N")  # type: ignore[attr-defined]


def _ring(ax, radius: float, style: str, colour: str, label: str) -> None:
    ring = np.linspace(0, 2 * math.pi, 100)
    ax.plot(ring, np.full(ring.size, radius), style, color=colour, lw=0.8, label=label)


def maps(scenario: str, rows: list[dict], folder: Path) -> list[Path]:
    """``push.png``: per phase (one polar panel each), the impulse every push up to which the walk
    survived (all five steps, no fall), by direction, with the plan's steps and with the step
    adjuster's; the nominal 30 N x 0.1 s push and the adjuster's target beside them. ``push.md``:
    the same as a table, per kg and with the largest impulse survived. Standing (``stand-push``):
    ``stand.png``, one panel with each stepping, and ``stand.md``, the table per direction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mass = total_mass()
    if scenario == "stand-push":
        fig = plt.figure(figsize=(7, 6.5))
        ax = fig.add_subplot(1, 1, 1, projection="polar")
        for stepping in STAND_STEPPING:
            dirs = sorted({r["direction_deg"] for r in rows if _value(r, "stepping") == stepping})
            if dirs:
                colour, style = STYLES[stepping]
                _polar(ax, dirs, [held(rows, d, stepping=stepping)[0] for d in dirs], style, colour, stepping)
        _ring(ax, STAND_PROBE_NS, ":", "tab:red", f"{STAND_PROBE_NS:g} N s")
        ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.12), fontsize=8)
        fig.suptitle("standing: every torso impulse up to this stood through [N s], by direction (forward up)")
        path = folder / "stand.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return [path, write_file(folder / "stand.md", "\n".join(stand_table(rows, mass)) + "\n")]
    fig = plt.figure(figsize=(12, 6))
    for i, phase in enumerate(("single", "double")):
        ax = fig.add_subplot(1, 2, i + 1, projection="polar")
        for stepping in STEPPING:
            dirs = sorted(
                {r["direction_deg"] for r in rows if r["phase"] == phase and _value(r, "stepping") == stepping}
            )
            if not dirs:
                continue
            colour, style = STYLES[stepping]
            upto = [held(rows, d, phase, stepping)[0] for d in dirs]
            _polar(ax, dirs, upto, style, colour, f"{stepping} steps")
        _ring(ax, NOMINAL_NS, "--", "k", f"nominal {NOMINAL_NS:g} N s")
        target = TARGET_NS_PER_KG * mass
        _ring(ax, target, ":", "tab:red", f"target {target:.1f} N s")
        ax.set_title(f"{phase} support")
        ax.legend(loc="lower left", bbox_to_anchor=(-0.2, -0.15), fontsize=8)
    fig.suptitle("every torso impulse up to this survived [N s], by direction (forward up)")
    path = folder / "push.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    text = [*table(rows, mass), "", *anchors_table(rows, mass)]
    return [path, write_file(folder / "push.md", "\n".join(text) + "\n")]
