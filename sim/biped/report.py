"""The biped's section of ``out/report.md``: one row per scenario, force vs position control."""

from __future__ import annotations

import json
from pathlib import Path

from sim.campaign import cell

ORDER = ("walk", "walk-position", "mass-plus-2kg", "com-offset", "push", "push-max")


def _load(out: Path) -> dict[str, dict]:
    runs = {}
    for name in ORDER:
        f = out / f"biped-{name}" / "metrics.json"
        if f.is_file():
            runs[name] = json.loads(f.read_text())
    return runs


def section(out: Path) -> list[str]:
    runs = _load(out)
    lines = [
        "## Biped: DCM walking under the whole-body QP (PyBullet, 1 kHz, generated C)",
        "",
        "Five steps of 0.30 m at 1.2 s per step. Tick = generated QP assembly + embedded dual active-set",
        "solve + torques, one C call (wall clock through ctypes on this machine; `roughgen bench` times it natively).",
        "Peak foot force counts after the first 0.3 s (the robot is dropped onto its soles at t = 0).",
        "The step adjuster (`step_adjust`, generated C) moves the step in progress from the measured DCM in every",
        "scenario; what the ankles can mend it leaves to them, so the unpushed walks keep the plan's steps.",
        "",
    ]
    if not runs:
        return [*lines, "not run (`roughgen sim biped-all`)", ""]
    lines += [
        "| scenario | control | fell | steps | DCM err rms / max [mm] | CoP outside support [s] | CoP rate rms [m/s] "
        "| peak foot force [N] | QP fails | QP iterations med / max | tick [us] med / p99 | max push [N] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in runs.items():
        lines.append(
            f"| {name} | {m['control']} | {cell(m['fell'])} | {m['steps_completed']}/{m['steps_planned']} "
            f"| {m['rms_dcm_err_m'] * 1e3:.1f} / {m['max_dcm_err_m'] * 1e3:.1f} | {cell(m['cop_outside_support_s'])} "
            f"| {cell(m['cop_rate_rms_m_s'], 2)} | {m['peak_foot_force_n']:.0f} | {m['qp_fail_ticks']} "
            f"| {m['qp_iterations_median']:.0f} / {m['qp_iterations_max']} "
            f"| {m['qp_time_us_median']:.0f} / {m['qp_time_us_p99']:.0f} | {cell(m.get('max_push_n'), 0)} |"
        )
    lines.append("")
    push = out / "sweeps" / "biped-push" / "push.md"
    if push.is_file():
        lines += [
            "### Pushes survived, the plan's steps against the step adjuster's (`roughgen sweep biped-push`)",
            "",
            *push.read_text().splitlines(),
            "",
            "Map: `out/sweeps/biped-push/push.png`.",
            "",
        ]
    stand = out / "sweeps" / "biped-stand" / "stand.md"
    if stand.is_file():
        lines += ["### Pushes stood through (`roughgen sweep biped-stand`)", "", *stand.read_text().splitlines(), ""]
    if "walk" in runs and "walk-position" in runs:
        f, p = runs["walk"], runs["walk-position"]
        lines += [
            f"Force vs position control, same plan: peak foot force {f['peak_foot_force_n']:.0f} vs "
            f"{p['peak_foot_force_n']:.0f} N, CoP rate rms {f['cop_rate_rms_m_s']:.2f} vs "
            f"{p['cop_rate_rms_m_s']:.2f} m/s "
            "(`out/biped/force_vs_position.png`).",
            "",
        ]
    return lines
