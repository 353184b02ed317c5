"""The six-track part of ``out/report.md``: every scenario's table and the paper's Table 3 beside ours."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from codegen.render import render_from
from sim.campaign import cell as _f
from sim.sixtrack.figures import (
    PAPER_MARGINS,
    PAPER_SINGLE_STEP_MEAN_FLIPPER_M,
    PAPER_TABLE3,
    claims,
    holds,
    lap_time_bound_s,
    less,
    slip_cause,
    spread_claims,
    tune_result,
)
from sim.sixtrack.run import CONTROLLERS, CONVERGED_M, SETTLED_M, STILL_SCRUB_M, plan_for
from sim.sixtrack.scenarios import SCENARIOS
from sim.sixtrack.spread import FOLDER as SPREAD_FOLDER
from sim.sixtrack.spread import fingerprint
from sim.sixtrack.tune import crossings, mean_com_err


def faster_lines(tune: dict | None, bound: float, limit: float) -> list[str]:
    """The tune's faster machines (its third stage) beside the circuit's lap bound on each: ``bound``
    [s] is the bound at the model's belt speed limit ``limit`` [m/s], and it scales as ``1 / limit``
    (the bound's speed profile is the limit times a function of the route)."""
    faster = (tune or {}).get("faster")
    if not faster:
        return []
    cells, rooms = [], []
    for b in faster["grid"]:
        by_course = faster["runs"][f"{b:g}"]
        lap, at = by_course.get("circuit", {}), bound * limit / b
        crossed = f"{b:g} m/s: {crossings(by_course)}/{len(by_course)} courses crossed"
        if lap.get("crossed"):
            rooms.append(room := less(at, lap["time_s"]))
            crossed += f", circuit {lap['time_s']:.1f} s against a bound of {at:.1f} s ({room:.1f} % room)"
        cells.append(crossed)
    paper = PAPER_MARGINS["time"][0]
    if not rooms:
        verdict = "on no faster machine did the tracker lap the circuit"
    elif max(rooms) < paper:
        verdict = (
            f"a controller lapping at the bound would beat it by at most {max(rooms):.1f} % on any of these "
            f"machines, under the paper's {paper} % margin"
        )
    else:
        verdict = f"on a faster machine there is room for the paper's {paper} % margin"
    return [
        "",
        "Is the tracker only at the limit because the machine is slow? The tune's last stage drives it at the "
        f"belt speed limit of faster machines (look-ahead {faster['lookahead']:g} m): {'; '.join(cells)}. "
        f"So {verdict}.",
    ]


#: Where ``roughgen sweep sixtrack-speed`` writes its table (under ``out``).
SPEED_SWEEP = Path("sweeps") / "sixtrack-speed" / "table.parquet"


@cache
def course_bounds() -> dict[str, tuple[float, float]]:
    """Per course: the least time at the belt speed limit alone (:func:`lap_time_bound_s`) and the
    plan's time at all of the machine's limits (:mod:`sim.sixtrack.pace`, from rest to rest) [s]."""
    out = {}
    for name, scn in SCENARIOS.items():
        plan = plan_for(scn)
        out[name] = (lap_time_bound_s(plan), plan.duration)
    return out


#: A unified crossing dominates a decoupled one when it takes at most this much of its time (and has
#: both a lower mean CoM error and a lower max slip norm); unified's fastest crossing is held to it too.
FRONT_TIME_SHARE = 1.05


def _crossed(r: dict) -> bool:
    return bool(r["crossed"]) and not r["tipped"]


def front_verdict(rows: list[dict]) -> list[str]:
    """For one course's sweep rows: which unified runs dominate each decoupled crossing (at most
    :data:`FRONT_TIME_SHARE` of its time, lower mean CoM error and lower max slip norm), and
    unified's fastest crossing against decoupled's."""
    unified = [r for r in rows if r["controller"] == "unified" and _crossed(r)]
    decoupled = sorted(
        (r for r in rows if r["controller"] == "decoupled" and _crossed(r)), key=lambda r: r["speed_mps"]
    )
    if not unified or not decoupled:
        return ["Against the decoupled tracker: " + ("unified" if not unified else "decoupled") + " never crossed."]
    cells, held = [], 0
    for d in decoupled:
        by = [
            f"{u['speed_mps']:g}"
            for u in sorted(unified, key=lambda r: r["speed_mps"])
            if u["time_s"] <= FRONT_TIME_SHARE * d["time_s"]
            and u["mean_com_err_m"] < d["mean_com_err_m"]
            and u["max_slip_norm_m"] < d["max_slip_norm_m"]
        ]
        held += bool(by)
        cells.append(
            f"{d['speed_mps']:g} m/s by unified at {', '.join(by)}" if by else f"{d['speed_mps']:g} m/s by none"
        )
    fast_u = min(unified, key=lambda r: r["time_s"])
    fast_d = min(decoupled, key=lambda r: r["time_s"])
    ratio = fast_u["time_s"] / fast_d["time_s"]
    return [
        f"Decoupled crossings dominated (a unified run in at most {FRONT_TIME_SHARE:g}x the time with a lower "
        f"mean CoM error and a lower max slip norm): {held}/{len(decoupled)}; " + "; ".join(cells) + ". "
        f"Fastest crossing: unified {fast_u['time_s']:.1f} s, decoupled {fast_d['time_s']:.1f} s, "
        f"{ratio:.3f}x ({'held' if ratio <= FRONT_TIME_SHARE else 'not held'}: at most {FRONT_TIME_SHARE:g}x)."
    ]


def front_lines(out: Path) -> list[str]:
    """The ``sixtrack-speed`` sweep's fronts, one table per course with its time bounds: each
    controller's crossing time, mean CoM error and max slip norm at each speed."""
    path = out / SPEED_SWEEP
    if not path.is_file():
        return []
    import pyarrow.parquet as pq

    rows = [r for r in pq.read_table(path).to_pylist() if r.get("error") is None]
    bounds = course_bounds()
    lines = ["### Speed against accuracy (`roughgen sweep sixtrack-speed`)", ""]
    lines.append(
        "The unified controller sets its own pace, at most the speed (its cap); a baseline cruises at it. Per "
        "run: crossing time s / mean CoM error m / max slip norm m (x: did not cross, t: tipped)."
    )
    for course in dict.fromkeys(r["course"] for r in rows):
        belt, plan = bounds.get(course, (float("nan"), float("nan")))
        mine = [r for r in rows if r["course"] == course]
        speeds = sorted({r["speed_mps"] for r in mine})
        controllers = list(dict.fromkeys(r["controller"] for r in mine))
        lines += [
            "",
            f"{course}: bound {belt:.1f} s at the belt speed limit, {plan:.1f} s at all the machine's limits "
            "from rest to rest.",
            "",
            "| speed m/s | " + " | ".join(controllers) + " |",
            "|---|" + "---|" * len(controllers),
        ]
        for v in speeds:
            cells = []
            for c in controllers:
                r = next((x for x in mine if x["controller"] == c and x["speed_mps"] == v), None)
                if r is None:
                    cells.append("-")
                    continue
                mark = "" if r["crossed"] and not r["tipped"] else (" t" if r["tipped"] else " x")
                cells.append(f"{r['time_s']:.1f} / {r['mean_com_err_m']:.4f} / {r['max_slip_norm_m']:.4f}{mark}")
            lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
        lines += ["", *front_verdict(mine)]
    return lines


def _lower_or_higher(percent: float) -> str:
    """A percentage from :func:`_less` in words: "20.0 % lower" or "3.8 % higher"."""
    return f"{abs(percent):.1f} % {'lower' if percent >= 0 else 'higher'}"


def section(out: Path) -> list[str]:
    """The six-track section of the report (``report.md.jinja`` over :func:`section_figures`), its lines."""
    text = render_from(Path(__file__).resolve().parent, "report.md.jinja", **section_figures(out))
    return text.removesuffix("\n").split("\n")


def _block(lines: list[str]) -> str:
    """Lines of a part the template places: its own blank lines at the ends are the template's to set."""
    return "\n".join(lines).strip("\n")


def section_figures(out: Path) -> dict:
    """Every figure of the section, from the runs' summaries in ``out`` and the tune's result."""
    runs = {}
    for name in SCENARIOS:
        f = out / f"sixtrack-{name}" / "summary.json"
        if f.is_file():
            runs[name] = json.loads(f.read_text())
    if not runs:
        return {"runs": {}}
    claimed = claims(runs)
    tune = tune_result()  # read once: the lap bound's paragraph and the tune's tables
    circ = runs.get("circuit", {})
    fig: dict = {
        "runs": runs,
        "f": _f,
        "circ": circ,
        "rows": [(name, c, by_ctrl[c]) for name, by_ctrl in runs.items() for c in CONTROLLERS if c in by_ctrl],
        "blocks": {"figures": _block(figure_lines(out, list(runs))), "faster": "", "scrub": ""},
        "table3": None,
        "tune": tune,
    }
    if all(c in circ for c in ("unified", "decoupled", "manual")):
        order = ("manual", "decoupled", "unified")
        keys = ("mean_com_err_m", "max_slip_norm_m", "v_max", "w_max", "time_s")
        fig["table3"] = [(c, list(zip(PAPER_TABLE3[c], [circ[c][k] for k in keys], strict=True))) for c in order]
        labels = (("com", "mean CoM error"), ("slip", "max slip norm"), ("time", "crossing time"))
        fig["margins"] = [
            (label, PAPER_MARGINS[key], (claimed[f"{key}_vs_decoupled"], claimed[f"{key}_vs_manual"]))
            for key, label in labels
        ]
        lap = plan_for(SCENARIOS["circuit"])
        fig["bound"] = bound = lap_time_bound_s(lap)
        d = circ["decoupled"]
        fig["room"] = (
            f"so no controller can be more than {less(bound, d['time_s']):.1f} % faster than it"
            if d["time_s"] >= bound
            else "under the bound: it cut the route's bends short"
        )
        fig["blocks"]["faster"] = _block(faster_lines(tune, bound, lap.p.v_track_max))
        pct = claimed["slip_comp_circuit"]
        fig["slip_comp"] = None if pct is None else _lower_or_higher(pct)
        fig["shares"] = [(c, circ[c]["load_share"]) for c in order[::-1] if "load_share" in circ[c]]
    comp = {n: pct for n in runs if (pct := claimed[f"slip_comp_{n}"]) is not None}
    fig["comp"] = [
        (n, runs[n]["unified"]["max_slip_norm_m"], runs[n]["unified-noslip"]["max_slip_norm_m"], _lower_or_higher(pct))
        for n, pct in comp.items()
    ]
    if comp:
        fig["blocks"]["scrub"] = _block(scrub_lines({n: runs[n] for n in comp}))
    fig["blocks"]["spread"] = _block(spread_lines(out))
    fig["blocks"]["fronts"] = _block(front_lines(out))
    if tune is not None:
        fig["tune_rows"] = [
            (
                f"{v:g}",
                [
                    f"{crossings(by)}/{len(by)} courses"
                    for by in (tune["runs"][c].get(f"{v:g}", {}) for c in tune["runs"])
                ],
            )
            for v in tune["grid"]
        ]
        chosen = ", ".join(f"{c} {v} m/s" for c, v in tune["chosen_speed"].items())
        used = ", ".join(f"{c} {circ[c].get('speed_mps')} m/s" for c in tune["chosen_speed"] if c in circ)
        la = tune.get("lookahead")
        fig["lookahead"] = None
        if la:
            rows = []
            for x in la["grid"]:
                by = la["runs"][f"{x:g}"]
                rows.append(
                    (
                        f"{x:g}",
                        f"{crossings(by)}/{len(by)}",
                        mean_com_err(by),
                        _f(by.get("circuit", {}).get("mean_com_err_m")),
                    )
                )
            fig["lookahead"] = {"speed": f"{la['speed']:g}", "rule": la["rule"], "rows": rows}
            chosen += f", decoupled look-ahead {la['chosen']} m"
            if "decoupled" in circ:
                used += f", decoupled look-ahead {circ['decoupled'].get('lookahead_m')} m"
        fig["chosen"], fig["used"] = chosen, used
    fig["single"] = runs.get("single-step", {}).get("unified")
    fig["paper_single"] = PAPER_SINGLE_STEP_MEAN_FLIPPER_M
    fig["scurve"] = runs.get("s-curve", {}).get("unified")
    fig["converged"], fig["settled"] = f"{CONVERGED_M:g}", f"{SETTLED_M:g}"
    unified = {name: by_ctrl["unified"] for name, by_ctrl in runs.items() if "unified" in by_ctrl}
    fig["fitted"] = [(name, m) for name, m in unified.items() if m.get("icr_ahead_m") is not None]
    return fig


def scrub_lines(runs: dict[str, dict[str, dict]]) -> list[str]:
    """Where each course's worst slip comes from, with compensation on and off: the flipper scrub in
    the run's worst slip window against the slip there, and the worst slip of the windows in which
    the flippers are still. The compensation acts on the belt speeds, one per side, shared by the
    side's three tracks; a flipper rotating about its joint while its track bears on the ground
    drags that contact along the belt, which no belt speed takes out."""
    cells = []
    for name, by_ctrl in runs.items():
        on, off = (by_ctrl[c].get("worst_slip_window") for c in ("unified", "unified-noslip"))
        if on is None or off is None:
            continue
        cause = " / ".join(slip_cause(w) for w in (on, off))
        still = " / ".join(_f(by_ctrl[c].get("max_slip_norm_still_m"), 4) for c in ("unified", "unified-noslip"))
        cells.append(
            f"| {name} | {on['t_end_s']:.1f} / {off['t_end_s']:.1f} | {on['slip_norm_m']:.4f} / "
            f"{off['slip_norm_m']:.4f} | {on['scrub_norm_m']:.4f} / {off['scrub_norm_m']:.4f} | {still} | {cause} |"
        )
    if not cells:
        return []
    return [
        "Where the worst slip comes from (unified / unified-noslip). The slip norm's window is the 1 s in which it "
        "peaks; the scrub is the same norm of the slip the flippers' own rotation causes, moving a loaded contact "
        "about the flipper joint. The compensation sets the belt speeds, one per side for three tracks, so it "
        "can act on the belts' slip but not on the flippers' scrub. Flippers still: the max slip norm over the "
        f"windows in which the scrub stays under {STILL_SCRUB_M * 100:g} cm, the belts' own slip, which shows "
        "whether the compensation lowers the slip it acts on. The last column: flippers where the scrub is at "
        "least half the slip, belts otherwise.",
        "",
        "| course | window ends at s | slip norm m | flipper scrub m | slip norm, flippers still m | mostly |",
        "|---|---|---|---|---|---|",
        *cells,
        "",
    ]


#: the paper's figures that each course's plots answer: error norms, then snapshots
PAPER_FIGURES = {
    "s-curve": ("7", "6"),
    "single-step": ("9", "8"),
    "trench": ("13", "12"),
    "short-step": ("15", "14"),
    "circuit": (None, "10"),
}


def figure_lines(out: Path, scenarios: list[str]) -> list[str]:
    """The unified controller's error norms and snapshots per course, embedded (paths relative to
    ``out``, where the report is written), with the paper's figures they correspond to; every run's
    own plots are listed."""
    lines = [
        "### Figures (unified controller)",
        "",
        "Every run has, in `out/sixtrack-<scenario>/<controller>/`: `errors.png` (error norms per flipper pair and "
        "of the CoM over time), `trajectory.png` (top view against the plan), `motion.png` (speed, yaw rate, and the "
        "slip, skid and flipper scrub norms over time, the quantities of the paper's Figure 17) and "
        "`snapshots.png` (rendered frames on the "
        "obstacles).",
        "",
    ]
    for name in scenarios:
        errors, snaps = (out / f"sixtrack-{name}" / "unified" / f for f in ("errors.png", "snapshots.png"))
        fig_err, fig_snap = PAPER_FIGURES.get(name, (None, None))
        if errors.is_file():
            like = f" (compare the paper's Figure {fig_err})" if fig_err else ""
            lines += [f"{name}, error norms{like}:", "", f"![{name} error norms]({errors.relative_to(out)})", ""]
        if snaps.is_file():
            like = f" (compare the paper's Figure {fig_snap})" if fig_snap else ""
            lines += [f"{name}, snapshots{like}:", "", f"![{name} snapshots]({snaps.relative_to(out)})", ""]
    return lines


def spread_lines(out: Path) -> list[str]:
    """The report's table of the claims over the start offsets of ``roughgen sim sixtrack-spread``."""
    title = "### Spread over start offsets (`roughgen sim sixtrack-spread`)"
    f = out / SPREAD_FOLDER / "summary.json"
    if not f.is_file():
        return [title, "", "Not measured: run `roughgen sim sixtrack-spread` (not part of `make demo`).", ""]
    spread = json.loads(f.read_text())
    if spread.get("fingerprint") != fingerprint():
        return [
            title,
            "",
            "Measured for code other than this (the fingerprint of the simulation, controller and model sources "
            "differs): run `roughgen sim sixtrack-spread` again.",
            "",
        ]
    offsets = [f"{mm:+g}" for mm in spread["offsets_mm"]]
    rows = {o: spread_claims(spread["runs"], o) for o in offsets}
    lines = [
        title,
        "",
        "The runs behind the claims again, with the start pose moved along its heading by a few millimetres. "
        "Margins in percent (unified lower or shorter than decoupled / manual; the paper's margins are the "
        "bounds); slip compensation: how much lower the max slip norm is with it than without (circuit / "
        "s-curve / single step); "
        f"s-curve: flat-part max flipper error (bound {SETTLED_M:g} m); single step: mean flipper error "
        f"(bound {PAPER_SINGLE_STEP_MEAN_FLIPPER_M} m).",
        "",
        "| start offset mm | CoM err % | max slip norm % | time % | slip compensation % | s-curve flat max m "
        "| single-step mean m |",
        "|---|---|---|---|---|---|---|",
    ]

    def pair(r: dict, key: str) -> str:
        return f"{_f(r[f'{key}_vs_decoupled'], 1)} / {_f(r[f'{key}_vs_manual'], 1)}"

    comps = ("slip_comp_circuit", "slip_comp_s-curve", "slip_comp_single-step")

    def comp(r: dict) -> str:
        return " / ".join(_f(r.get(k), 1) for k in comps)

    for o, r in rows.items():
        lines.append(
            f"| {o} | {pair(r, 'com')} | {pair(r, 'slip')} | {pair(r, 'time')} | {comp(r)} | "
            f"{_f(r['s_curve_flat_max_m'], 4)} | {_f(r['single_step_mean_m'], 4)} |"
        )

    def held(*keys: str) -> str:
        counts = []
        for key in keys:
            verdicts = [holds(key, r.get(key)) for r in rows.values()]
            counts.append(f"{sum(v is True for v in verdicts)}/{sum(v is not None for v in verdicts)}")
        return " / ".join(counts)

    lines += [
        f"| held at | {held('com_vs_decoupled', 'com_vs_manual')} | {held('slip_vs_decoupled', 'slip_vs_manual')} | "
        f"{held('time_vs_decoupled', 'time_vs_manual')} | {held(*comps)} | {held('s_curve_flat_max_m')} | "
        f"{held('single_step_mean_m')} |",
        "",
        f"The unified controller crossed every course without tipping at {held('unified_crossed')} offsets.",
        "",
    ]
    circuit = spread["runs"].get("circuit", {})
    causes = {
        c: [slip_cause(w) for m in circuit.get(c, {}).values() if (w := m.get("worst_slip_window"))]
        for c in ("unified", "unified-noslip")
    }
    if all(causes.values()):
        lines += [
            "The circuit's worst slip window was mostly the flippers' scrub at "
            + " and ".join(f"{v.count('flippers')}/{len(v)} offsets for {c}" for c, v in causes.items())
            + ".",
            "",
        ]
    if still := [v for r in rows.values() if (v := r.get("slip_comp_still_circuit")) is not None]:
        lines += [
            f"Where the flippers were still (scrub under {STILL_SCRUB_M * 100:g} cm in the window), slip "
            f"compensation lowered the circuit's max slip norm at {held('slip_comp_still_circuit')} offsets "
            f"({min(still):+.1f} to {max(still):+.1f} %).",
            "",
        ]
    return lines
