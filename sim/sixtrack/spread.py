"""How far the six-track figures that the claims rest on move when the start pose moves a little.

The simulation is deterministic, but a run is sensitive to where it starts: a track meets a step's
edge a tick earlier or later, and every contact after that differs. A margin that holds at one start
pose and not at the next few is not shown. ``roughgen sim sixtrack-spread`` reruns the runs behind
the claims (the circuit for every controller, the s-curve and the single step with slip
compensation on and off) with the start pose moved along its heading by each of
:data:`OFFSETS_MM`, and writes their figures to ``out/sixtrack-spread/summary.json``, with a
fingerprint of the code the runs depend on. The report prints the spread only while that
fingerprint matches the code.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from base import paths
from base.errors import BadValueError
from base.say import say as _say
from sim.campaign import Campaign, atomic_dir
from sim.fingerprint import run_fingerprint
from sim.sixtrack.campaign import route_length
from sim.sixtrack.run import load_library, run
from sim.sixtrack.run import scenario as get_scenario
from sim.sixtrack.scenarios import SCENARIOS

#: [mm] start pose offsets along the start heading (0: the demo's run)
OFFSETS_MM = (-4.0, -2.0, 0.0, 2.0, 4.0)
#: the runs behind the claims: scenario -> controllers
RUNS = {
    "circuit": ("unified", "unified-noslip", "decoupled", "manual"),
    "s-curve": ("unified", "unified-noslip"),
    "single-step": ("unified", "unified-noslip"),
}
KEPT = (
    "crossed",
    "tipped",
    "time_s",
    "mean_flipper_err_m",
    "mean_com_err_m",
    "max_slip_norm_m",
    "flat_flipper_err_max_m",
    "worst_slip_window",
    "max_slip_norm_still_m",
)
FOLDER = "sixtrack-spread"


def fingerprint(base: Path | None = None) -> str:
    """What the runs depend on (:func:`sim.fingerprint.run_fingerprint` from this module): the modules
    they import and the data beside them, the generated C, the compiler and flags, the pins."""
    return run_fingerprint(__name__, "sixtrack", base or paths.install_root())


def variant(controller: str, offset_mm: float) -> str:
    """The campaign's name for a controller at a start offset: ``unified@+2``."""
    return f"{controller}@{offset_mm:+g}"


def _parse(name: str) -> tuple[str, float]:
    controller, _, mm = name.partition("@")
    return controller, float(mm)


def run_one(scenario: str, name: str) -> dict:
    """One run of ``scenario`` with ``name``'s controller, its start moved by ``name``'s offset: the
    kept figures."""

    controller, mm = _parse(name)
    scn = get_scenario(scenario)
    x, y, yaw = scn.start
    d = mm / 1000.0
    scn = dataclasses.replace(scn, start=(x + d * math.cos(yaw), y + d * math.sin(yaw), yaw))
    lib = load_library() if controller.startswith("unified") else None
    metrics, _ = run(scn, controller, lib)
    kept = {k: metrics[k] for k in KEPT}
    _say(
        f"spread {scenario}/{name}: {'crossed' if kept['crossed'] else 'did not cross'} in "
        f"{kept['time_s']:.1f} s, mean CoM error {kept['mean_com_err_m']:.4f} m, max slip norm "
        f"{kept['max_slip_norm_m']:.4f} m"
    )
    return kept


def campaign(offsets: tuple[float, ...] = OFFSETS_MM, out_root: Path | None = None) -> Campaign:
    """Every run of :data:`RUNS` at every offset; its result (also written to
    ``out/sixtrack-spread/summary.json``) is the figures by scenario, controller and offset."""

    if not offsets or any(not math.isfinite(mm) or abs(mm) > 100.0 for mm in offsets):
        raise BadValueError(f"start offsets must be a few finite millimetres (at most 100), got {offsets!r}")
    load_library()  # build once, before the workers start
    root = out_root or paths.out_dir()
    code = fingerprint()  # of the code the runs start with
    length = {s: route_length(SCENARIOS[s].waypoints) for s in RUNS}  # longest first, as in the demo's campaign

    def finish(results: dict[str, dict[str, dict]]) -> dict:
        runs = {
            s: {c: {f"{mm:+g}": results[s][variant(c, mm)] for mm in offsets} for c in ctrls}
            for s, ctrls in RUNS.items()
        }
        summary = {"fingerprint": code, "offsets_mm": list(offsets), "runs": runs}
        with atomic_dir(root / FOLDER) as tmp:
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        return summary

    return Campaign(
        "sixtrack",
        fn=run_one,
        pairs=[(s, variant(c, mm)) for s, ctrls in RUNS.items() for c in ctrls for mm in offsets],
        cost=lambda s, _v: length[s],
        finish=finish,
    )
