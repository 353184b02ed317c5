"""The six-track part of ``out/report.md``: every scenario's table and the paper's Table 3 beside ours."""

from __future__ import annotations

import json
from pathlib import Path

from sim.campaign import cell as _f
from sim.sixtrack.run import CONTROLLERS, CONVERGED_M, SETTLED_M
from sim.sixtrack.scenarios import SCENARIOS
from sim.sixtrack.tune import RESULT, crossings, mean_com_err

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


def _less(ours: float, theirs: float) -> float:
    """How much lower ``ours`` is than ``theirs``, in percent."""
    return 100.0 * (theirs - ours) / theirs


def _lower_or_higher(percent: float) -> str:
    """A percentage from :func:`_less` in words: "20.0 % lower" or "3.8 % higher"."""
    return f"{abs(percent):.1f} % {'lower' if percent >= 0 else 'higher'}"


def section(out: Path) -> list[str]:
    lines = ["## Six-track robot in PyBullet (generated controller at 50 Hz)", ""]
    runs = {}
    for name in SCENARIOS:
        f = out / f"sixtrack-{name}" / "summary.json"
        if f.is_file():
            runs[name] = json.loads(f.read_text())
    if not runs:
        return [*lines, "not run (`roughgen sim sixtrack-all`)", ""]
    lines += [
        "Errors are measured in space against the plan (CoM projected on the route), the same way for every",
        "controller. Slip norm: RMS over the six tracks of the distance the belts slip along themselves in a",
        "1 s window (the slip the ratio rho models); skid norm: the same across the belts (the sideways scrub",
        "of a skid-steered turn). Deadline misses: ticks whose controller call took more CPU time than the",
        "20 ms period (for the unified controller that is the Python loader's call around the C step).",
        "",
        "| scenario | controller | crossed | tipped | time s | mean flipper err m | max err front / middle / rear m "
        "| mean CoM err m | max slip norm m | max skid norm m | v max m/s | w max rad/s | ticks | deadline misses |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, by_ctrl in runs.items():
        for c in CONTROLLERS:
            m = by_ctrl.get(c)
            if m is None:
                continue
            mx = m["max_flipper_err_m"]
            lines.append(
                f"| {name} | {c} | {_f(m['crossed'])} | {_f(m['tipped'])} | {m['time_s']:.1f} | "
                f"{_f(m['mean_flipper_err_m'])} | {_f(mx['front'])} / {_f(mx['middle'])} / {_f(mx['rear'])} | "
                f"{_f(m['mean_com_err_m'])} | {_f(m['max_slip_norm_m'])} | {_f(m.get('max_skid_norm_m'))} | "
                f"{_f(m['v_max'], 2)} | "
                f"{_f(m['w_max'], 2)} | {m['ticks']} | {m['deadline_misses']} |"
            )
    lines.append("")
    circ = runs.get("circuit", {})
    if all(c in circ for c in ("unified", "decoupled", "manual")):
        lines += [
            "### Circuit: the paper's Table 3 beside ours (same course, same run)",
            "",
            "| controller | mean CoM err m (paper / ours) | max slip norm m | v max m/s | w max rad/s | time s |",
            "|---|---|---|---|---|---|",
        ]
        for c in ("manual", "decoupled", "unified"):
            m, p = circ[c], PAPER_TABLE3[c]
            ours = (m["mean_com_err_m"], m["max_slip_norm_m"], m["v_max"], m["w_max"], m["time_s"])
            cells = [f"{a:.3g} / {b:.3g}" for a, b in zip(p, ours, strict=True)]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
        u, d, man = circ["unified"], circ["decoupled"], circ["manual"]
        lines += [
            "",
            "| unified lower than (decoupled, manual) by | paper | ours |",
            "|---|---|---|",
        ]
        for key, label, metric in (
            ("com", "mean CoM error", "mean_com_err_m"),
            ("slip", "max slip norm", "max_slip_norm_m"),
            ("time", "crossing time", "time_s"),
        ):
            margin = (_less(u[metric], d[metric]), _less(u[metric], man[metric]))
            paper = PAPER_MARGINS[key]
            lines.append(f"| {label} | {paper[0]:.1f} % / {paper[1]:.1f} % | {margin[0]:.1f} % / {margin[1]:.1f} % |")
        if "unified-noslip" in circ:
            off = circ["unified-noslip"]
            lines += [
                "",
                f"Slip compensation on vs off (unified vs unified-noslip, circuit): max slip norm "
                f"{u['max_slip_norm_m']:.4f} vs {off['max_slip_norm_m']:.4f} m "
                f"({_lower_or_higher(_less(u['max_slip_norm_m'], off['max_slip_norm_m']))}), mean CoM error "
                f"{u['mean_com_err_m']:.3f} vs {off['mean_com_err_m']:.3f} m.",
            ]
        shares = [(c, circ[c]["load_share"]) for c in ("unified", "decoupled", "manual") if "load_share" in circ[c]]
        if shares:
            stands = "; ".join(f"{c} {ls['front']:.2f} / {ls['middle']:.2f} / {ls['rear']:.2f}" for c, ls in shares)
            lines += [
                "",
                "What the machine stands on over the lap (mean share of the ground's normal force on the "
                f"front / middle / rear tracks): {stands}.",
            ]
        lines.append("")
    pairs = [
        (n, r["unified"], r["unified-noslip"]) for n, r in runs.items() if {"unified", "unified-noslip"} <= r.keys()
    ]
    if pairs:
        each = "; ".join(
            f"{n} {a['max_slip_norm_m']:.4f} vs {b['max_slip_norm_m']:.4f} m "
            f"({_lower_or_higher(_less(a['max_slip_norm_m'], b['max_slip_norm_m']))})"
            for n, a, b in pairs
        )
        lines += [f"Slip compensation on vs off, every course (unified vs unified-noslip, max slip norm): {each}.", ""]
    tune_file = RESULT
    if tune_file.is_file():
        tune = json.loads(tune_file.read_text())
        lines += [
            "### Baseline tune (`roughgen sim sixtrack-tune`, kept in `sim/sixtrack/tune.json`: " + tune["rule"] + ")",
            "",
            "| speed m/s | " + " | ".join(tune["runs"]) + " |",
            "|---|" + "---|" * len(tune["runs"]),
        ]
        for v in tune["grid"]:
            cells = []
            for c in tune["runs"]:
                by_course = tune["runs"][c].get(f"{v:g}", {})
                cells.append(f"{crossings(by_course)}/{len(by_course)} courses")
            lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
        chosen = ", ".join(f"{c} {v} m/s" for c, v in tune["chosen_speed"].items())
        used = ", ".join(f"{c} {circ[c].get('speed_mps')} m/s" for c in tune["chosen_speed"] if c in circ)
        la = tune.get("lookahead")
        if la:
            lines += [
                "",
                f"Then the decoupled tracker's pure-pursuit look-ahead, at {la['speed']:g} m/s ({la['rule']}):",
                "",
                "| look-ahead m | courses crossed | mean CoM err m over the courses | circuit mean CoM err m |",
                "|---|---|---|---|",
            ]
            for x in la["grid"]:
                by_course = la["runs"][f"{x:g}"]
                crossed = f"{crossings(by_course)}/{len(by_course)}"
                circuit = _f(by_course.get("circuit", {}).get("mean_com_err_m"))
                lines.append(f"| {x:g} | {crossed} | {mean_com_err(by_course):.3f} | {circuit} |")
            chosen += f", decoupled look-ahead {la['chosen']} m"
            if "decoupled" in circ:
                used += f", decoupled look-ahead {circ['decoupled'].get('lookahead_m')} m"
        lines += ["", f"Chosen by the tuning: {chosen}; used in the runs above: {used}.", ""]
    single = runs.get("single-step", {}).get("unified")
    if single:
        lines += [
            f"Single-step, unified: mean flipper error {single['mean_flipper_err_m']:.4f} m "
            f"(paper {PAPER_SINGLE_STEP_MEAN_FLIPPER_M} m), max roll {single['max_roll_deg']:.1f} deg.",
            "",
        ]
    scurve = runs.get("s-curve", {}).get("unified")
    if scurve:
        lines += [
            f"S-curve, unified: converged (all error norms < {CONVERGED_M:g} m for 1 s) at t = "
            f"{_f(scurve['converged_s'], 1)} s, settled (all flipper errors < {SETTLED_M:g} m for 1 s) at t = "
            f"{_f(scurve.get('settled_s'), 1)} s; on flat parts after that, flipper error mean "
            f"{_f(scurve['flat_flipper_err_mean_m'])} m, max {_f(scurve['flat_flipper_err_max_m'], 4)} m "
            f"(bound {SETTLED_M:g} m).",
            "",
        ]
    unified = {name: by_ctrl["unified"] for name, by_ctrl in runs.items() if "unified" in by_ctrl}
    fitted = {name: m for name, m in unified.items() if m.get("icr_ahead_m") is not None}
    if fitted:
        measured = ", ".join(
            f"{name} {m['icr_ahead_m']:.2f} m (plan {_f(m.get('plan_icr_ahead_m'), 2)} m)" for name, m in fitted.items()
        )
        lines += [
            "Skid-steer sideslip: the plan turns the heading in as if the machine turned about a point ahead of "
            f"its CoM (`PlanConfig.icr_ahead`); that point fitted from the unified runs' level turns: {measured}.",
            "",
        ]
    return lines
