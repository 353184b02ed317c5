"""The six-track figures the report shows and the claims rest on, computed from the runs' summaries
(the report renders them: :mod:`sim.sixtrack.report`)."""

from __future__ import annotations

import json

import numpy as np

from sim.sixtrack.planner import Plan
from sim.sixtrack.pose import belt_limited_speed
from sim.sixtrack.run import SETTLED_M
from sim.sixtrack.tune import RESULT

#: The paper's Table 3 (circular field): mean CoM error [m], max slip norm [m], v_max [m/s],
#: w_max [rad/s], time [s].
PAPER_TABLE3 = {
    "manual": (0.194, 0.228, 0.824, 0.723, 197.0),
    "decoupled": (0.133, 0.186, 0.682, 0.515, 171.0),
    "unified": (0.115, 0.149, 0.627, 0.491, 155.0),
}


#: The paper's margins of its controller over (prior art, manual): CoM error, max slip, time.
PAPER_MARGINS = {"com": (13.5, 40.7), "slip": (19.9, 34.6), "time": (9.3, 21.3)}


PAPER_SINGLE_STEP_MEAN_FLIPPER_M = 0.029


def lap_time_bound_s(plan: Plan) -> float:
    """The least time to drive ``plan``'s route with both belts within the belt speed limit [s]: the
    centre moves at most ``v_max / (1 + kappa B / 2)`` where the route's curvature is ``kappa``
    (starting from rest and accelerating are left out, so it is a lower bound)."""
    v = belt_limited_speed(plan.p, np.abs(np.gradient(plan.psi, plan.s)))
    return float(np.sum(np.diff(plan.s) / (0.5 * (v[1:] + v[:-1]))))


def tune_result() -> dict | None:
    """The kept baseline tune (:data:`sim.sixtrack.tune.RESULT`), if there is one."""
    return json.loads(RESULT.read_text()) if RESULT.is_file() else None


def less(ours: float, theirs: float) -> float:
    """How much lower ``ours`` is than ``theirs``, in percent."""
    return 100.0 * (theirs - ours) / theirs


def slip_cause(window: dict[str, float]) -> str:
    """What slipped in a worst slip window: ``flippers`` where their scrub is at least half the slip."""
    return "flippers" if window["scrub_norm_m"] >= 0.5 * window["slip_norm_m"] else "belts"


def claims(runs: dict[str, dict[str, dict]]) -> dict[str, float | None]:
    """The figures the claims rest on, from one set of runs (course -> controller -> metrics; None
    where a run is missing): the unified controller's margins over (decoupled, manual) on the
    circuit in percent (``<com|slip|time>_vs_<baseline>``), how much lower its max slip norm is with
    slip compensation than without on each course (``slip_comp_<course>``; ``slip_comp_still_<course>``
    the same for the max over the windows in which the flippers are still), whether it crossed every
    course without tipping (1 or 0), and the s-curve's and the single step's flipper errors [m]."""
    circ = runs.get("circuit", {})
    u, d, man = (circ.get(c) for c in ("unified", "decoupled", "manual"))
    out: dict[str, float | None] = {}
    for key, metric in (("com", "mean_com_err_m"), ("slip", "max_slip_norm_m"), ("time", "time_s")):
        out[f"{key}_vs_decoupled"] = less(u[metric], d[metric]) if u and d else None
        out[f"{key}_vs_manual"] = less(u[metric], man[metric]) if u and man else None
    for course, by_ctrl in runs.items():
        on, off = by_ctrl.get("unified"), by_ctrl.get("unified-noslip")
        out[f"slip_comp_{course}"] = less(on["max_slip_norm_m"], off["max_slip_norm_m"]) if on and off else None
        a, b = (m.get("max_slip_norm_still_m") if m else None for m in (on, off))
        out[f"slip_comp_still_{course}"] = less(a, b) if a is not None and b else None
    unified = [r["unified"] for r in runs.values() if "unified" in r]
    out["unified_crossed"] = float(all(m["crossed"] and not m["tipped"] for m in unified)) if unified else None
    scurve, single = (runs.get(c, {}).get("unified") for c in ("s-curve", "single-step"))
    out["s_curve_flat_max_m"] = scurve["flat_flipper_err_max_m"] if scurve else None
    out["single_step_mean_m"] = single["mean_flipper_err_m"] if single else None
    return out


def spread_claims(runs: dict[str, dict[str, dict[str, dict]]], offset: str) -> dict[str, float | None]:
    """:func:`claims` of the spread's runs (course -> controller -> offset -> metrics) at one offset."""
    return claims({s: {c: by[offset] for c, by in r.items() if offset in by} for s, r in runs.items()})


def holds(key: str, value: float | None) -> bool | None:
    """Whether one claim holds at one offset (None: not run)."""
    if value is None:
        return None
    if key == "s_curve_flat_max_m":
        return value <= SETTLED_M
    if key == "single_step_mean_m":
        return value <= PAPER_SINGLE_STEP_MEAN_FLIPPER_M
    if key.startswith("slip_comp_"):
        return value > 0.0
    if key == "unified_crossed":
        return value == 1.0
    claim, _, baseline = key.partition("_vs_")
    return value >= PAPER_MARGINS[claim][0 if baseline == "decoupled" else 1]
