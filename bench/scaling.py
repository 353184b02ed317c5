"""How the generated dynamics scale with the robot: ops, C size, generation and compile cost, and time
against Pinocchio's, for robots from 6 to 66 velocities.

The robots: the shipped biped, five from ``example-robot-data`` (a dev dependency: UR5 and Panda on
fixed bases, Panda with its mimic finger; ANYmal with a Kinova arm, Unitree G1 with 29 joints, Talos
reduced) and synthetic chains of revolute links on a floating base (15, 30 and 60 links). A robot from
``example-robot-data`` is copied into ``build/bench/scaling/<robot>/model.urdf`` (with a
``frames.toml`` giving its base where its root has mass) with the changes listed in the table: but on
Panda, ``mimic`` joints become fixed (the harness times Pinocchio's ABA and RNEA derivatives, which
refuse a mimic joint; Panda's row has none of those two), and a link inertia that breaks the triangle
inequality (a sensor's, of a few grams) is raised to the nearest that meets it.
Both sides read that same file, so the comparison stays like-for-like.

For each robot the URDF functions are built, rendered and compiled as ``roughgen generate`` and the
bench do, into ``build/bench/scaling/<robot>/`` (the project's ``generated/`` is not touched), and the
Pinocchio harness of :mod:`bench.pinocchio` times them beside plain Pinocchio and Pinocchio's own
generated code (:mod:`bench.pinocchio_codegen`; here only each quantity's variant that was fastest on
the biped, :data:`~bench.pinocchio_codegen.FASTEST`: the others take minutes to compile at nv 66).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from base import paths
from base.owned import staged_file
from bench import native
from bench import pinocchio as pb
from bench import pinocchio_codegen as pcg
from codegen.generate import render_def, tools
from models.common.inertia import check_link_inertia
from models.common.urdf import URDFError
from models.common.urdf_model import FRAMES_FILE, leaf_links
from models.common.urdf_model import build as urdf_build
from models.common.urdf_tree import Inertial

Progress = Callable[[str], None]

#: The functions every robot generates.
DYNAMICS = ("mass_matrix", "bias_forces", "inverse_dynamics", "forward_dynamics", "rnea_derivatives")
#: Samples per quantity and build, and each sample's target duration (ns).
SAMPLES, TARGET_NS = 200, 20_000


@dataclass(frozen=True)
class Robot:
    name: str
    source: str  # where it comes from, for the table
    path: Callable[[], Path | None]  # the URDF (None: not installed)
    base: str | None = None  # given where the root link's mass would make it floating
    mimic: bool = False  # keeps its mimic joints


def _erd(relative: str) -> Callable[[], Path | None]:
    def find() -> Path | None:
        for prefix in pb.prefixes():
            path = prefix / "share" / "example-robot-data" / "robots" / relative
            if path.is_file():
                return path
        return None

    return find


def chain_urdf(n: int) -> str:
    """A floating base carrying ``n`` revolute links in a chain, axes cycling z, y, x, links 0.1 m apart."""
    axes = ("0 0 1", "0 1 0", "1 0 0")
    inertial = (
        '<inertial><origin xyz="0.05 0 0"/><mass value="{m}"/>'
        '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    parts = [f'<robot name="chain{n}">', f'<link name="base">{inertial.format(m=5.0, i=0.05)}</link>']
    for k in range(n):
        parent = "base" if k == 0 else f"link{k - 1}"
        parts.append(f'<link name="link{k}">{inertial.format(m=1.0, i=0.002)}</link>')
        parts.append(
            f'<joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="link{k}"/>'
            f'<origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="{axes[k % 3]}"/>'
            '<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>'
        )
    return "\n".join([*parts, "</robot>"]) + "\n"


def _chain(n: int) -> Callable[[], Path | None]:
    def make() -> Path:
        path = paths.build_dir() / "bench" / "scaling" / f"chain{n}.source.urdf"
        path.parent.mkdir(parents=True, exist_ok=True)
        return native.write_changed(path, chain_urdf(n))

    return make


ROBOTS = (
    Robot("ur5", "example-robot-data ur5_robot.urdf", _erd("ur_description/urdf/ur5_robot.urdf")),
    Robot("panda", "example-robot-data panda.urdf", _erd("panda_description/urdf/panda.urdf"), "fixed", True),
    Robot("biped", "shipped", lambda: paths.install_root() / "models" / "biped" / "model.urdf"),
    Robot(
        "anymal_kinova",
        "example-robot-data anymal-kinova.urdf",
        _erd("anymal_b_simple_description/robots/anymal-kinova.urdf"),
    ),
    Robot("g1", "example-robot-data g1_29dof_rev_1_0.urdf", _erd("g1_description/urdf/g1_29dof_rev_1_0.urdf")),
    Robot("talos", "example-robot-data talos_reduced.urdf", _erd("talos_data/robots/talos_reduced.urdf")),
    Robot("chain15", "synthetic", _chain(15)),
    Robot("chain30", "synthetic", _chain(30)),
    Robot("chain60", "synthetic", _chain(60)),
)


def prepare(source: Path, out: Path, keep_mimic: bool = False) -> list[str]:
    """Copy ``source`` to ``out`` with mimic joints fixed (unless ``keep_mimic``) and unphysical link
    inertias mended; the changes."""
    tree = ET.parse(source)
    changes = []
    for joint in tree.getroot().iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and not keep_mimic:
            joint.remove(mimic)
            joint.set("type", "fixed")
            changes.append(f"joint {joint.get('name')}: mimic -> fixed")
    keys = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}
    for link in tree.getroot().iter("link"):
        el = link.find("inertial/inertia")
        if el is None:
            continue
        i = np.zeros((3, 3))
        for k, (a, b) in keys.items():
            i[a, b] = i[b, a] = float(el.get(k, "0"))
        try:
            check_link_inertia(str(link.get("name")), Inertial(1.0, np.zeros(3), i))
            continue
        except URDFError:
            pass
        w, v = np.linalg.eigh(i)  # ascending
        fixed = np.maximum(w, 0.0)
        fixed[:2] += max(fixed[2] - fixed[0] - fixed[1], 0.0) / 2
        mended = v @ np.diag(fixed) @ v.T
        for k, (a, b) in keys.items():
            el.set(k, repr(float(mended[a, b])))
        changes.append(
            f"link {link.get('name')}: inertia moments {np.round(w, 9).tolist()} -> {np.round(fixed, 9).tolist()}"
        )
    with staged_file(out) as tmp:
        tree.write(tmp)
    return changes


def _write(folder: Path, files: dict[str, str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        native.write_changed(folder / name, text)


def pipeline(urdf: Path, name: str, base: str | None = None) -> dict[str, float | str]:
    """What a user waits for: ``roughgen init``, ``generate --urdf`` (the default functions) and ``build
    --target host`` in a fresh project with an empty object cache, each step's wall seconds and its
    peak memory (the compiler's, for the build)."""
    out: dict[str, float | str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        project = Path(tmp) / "project"
        env = {**os.environ, "ROUGHGEN_OBJ_CACHE": str(Path(tmp) / "objects")}
        env.pop("ROUGHGEN_ROOT", None)
        steps = {
            "init": [sys.executable, "-m", "roughgen.cli", "init", str(project)],
            "generate": [
                *(sys.executable, "-m", "roughgen.cli", "generate", "--urdf", str(urdf), "--name", name),
                *(("--base", base) if base else ()),
            ],
            "build": [sys.executable, "-m", "roughgen.cli", "build", "--target", "host", name],
        }
        for step, cmd in steps.items():
            proc, seconds, peak = native.measured(cmd, cwd=project if step != "init" else None, env=env)
            if proc.returncode != 0:
                return {"failed": f"{step}: {(proc.stderr or proc.stdout).strip().splitlines()[-1:]}"}
            if step != "init":
                out[f"{step}_s"], out[f"{step}_peak_mb"] = round(seconds, 2), round(peak, 1)
    out["total_s"] = round(float(out["generate_s"]) + float(out["build_s"]), 2)
    return out


def measure(robot: Robot, progress: Progress) -> dict[str, Any]:
    """One robot's row (``{"skipped": why}`` when it cannot be measured)."""
    source = robot.path()
    if source is None:
        return {"skipped": f"{robot.source} is not installed (pip install example-robot-data)", "source": robot.source}
    folder = paths.build_dir() / "bench" / "scaling" / robot.name
    urdf = folder / "model.urdf"
    changes = prepare(source, urdf, keep_mimic=robot.mimic)
    settings = folder / FRAMES_FILE  # the base, read by both sides
    if robot.base:
        settings.write_text(f'base = "{robot.base}"\n')
    else:
        settings.unlink(missing_ok=True)
    t0 = time.perf_counter()
    tree = pb.robot_tree(urdf)
    nv = (6 if tree.floating else 0) + len(tree.independent)
    mdef = urdf_build(robot.name, tree, leaf_links(tree), DYNAMICS)
    files, manifest = render_def(mdef, f"scaling:{robot.name}", lambda _msg: None)
    generate_s = time.perf_counter() - t0
    gen = folder / "generated"
    _write(gen, {**files, "manifest.json": json.dumps(manifest, indent=2, sort_keys=True) + "\n"})
    progress(f"bench scaling: {robot.name} (nv {nv}): generated in {generate_s:.1f} s, compiling")
    built = pb.build_from(robot.name, gen, manifest, urdf, folder / "bench", codegen_only=pcg.FASTEST)
    row: dict[str, Any] = {
        "source": robot.source,
        "nv": nv,
        "base": tree.base,
        "mimic": len(tree.moving) - len(tree.independent),
        "changes": changes,
        "generate_s": round(generate_s, 2),
    }
    if isinstance(built, pb.Skip):
        return {**row, "skipped": built.reason}
    timed = pb.run(built, SAMPLES, TARGET_NS)
    row["pipeline"] = pipeline(urdf, robot.name, robot.base)
    row["compile"] = built.compile
    row["compile_s"] = round(sum(c.get("seconds", 0.0) for c in built.compile.values()), 2)
    row["gcc_peak_mb"] = max((c.get("peak_mb", 0.0) for c in built.compile.values()), default=0.0)
    if "skipped" in timed:
        return {**row, "skipped": timed["skipped"]}
    row["quantities"] = timed["quantities"]
    row["max_rel_diff"] = timed["max_rel_diff"]
    row["refused_by_pinocchio"] = timed.get("refused_by_pinocchio", [])
    for key in ("codegen_skipped", "codegen_cost"):
        if key in timed:
            row[key] = timed[key]
    progress(f"bench scaling: {robot.name}: {pb.summary(timed)}")
    return row


def run_scaling(progress: Progress = print, robots: tuple[Robot, ...] = ROBOTS) -> dict[str, Any]:
    """Every robot's row, and the plot of time against nv (``out/bench_scaling.png``)."""
    rows = {r.name: measure(r, progress) for r in robots}
    out: dict[str, Any] = {"robots": rows, "tools": tools()}
    picture = plot(rows, paths.out_dir() / "bench_scaling.png")
    if picture is not None:
        out["plot"] = picture.name
    return out


def plot(rows: dict[str, Any], path: Path) -> Path | None:
    """Generated and Pinocchio time against nv, one panel per quantity (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = {k: r for k, r in rows.items() if "quantities" in r}
    if not done:
        return None
    names = ["mass_matrix+bias_forces", "forward_dynamics", "rnea_derivatives"]
    fig, axes = plt.subplots(1, len(names), figsize=(13, 4))
    for ax, q in zip(axes, names, strict=True):
        pts = sorted((r["nv"], r["quantities"][q]) for r in done.values() if q in r["quantities"])
        if not pts:
            ax.set_visible(False)
            continue
        nv = [p[0] for p in pts]
        ax.plot(nv, [p[1]["generated_ns"] / 1000 for p in pts], "o-", label="generated C")
        ax.plot(nv, [p[1]["pinocchio_ns"] / 1000 for p in pts], "s--", label="Pinocchio (fastest variant)")
        made = [(x, p["codegen_ns"] / 1000) for x, p in pts if "codegen_ns" in p]
        if made:
            ax.plot(*zip(*made, strict=True), "^:", label="Pinocchio codegen (fastest variant)")
        for x, p in pts:
            lo, hi = min(p["generated_ns_builds"]) / 1000, max(p["generated_ns_builds"]) / 1000
            ax.vlines(x, lo, hi, color="C0", alpha=0.5)
        ax.set_yscale("log")
        ax.set_xlabel("nv")
        ax.set_ylabel("us per call")
        ax.set_title(q)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def markdown(bench: dict[str, Any]) -> list[str]:
    """The report's scaling table (none without a ``scaling`` section)."""
    section = bench.get("scaling")
    if not section:
        return []
    lines = [
        "### Scaling with the robot's size (generated C vs Pinocchio's generated code and plain Pinocchio, each "
        "at its fastest; ratio = generated / peer)",
        "",
        "Each cell: generated / Pinocchio's generated code, then generated / plain Pinocchio (the median over the "
        "builds and their range; `-` where Pinocchio's generated code was not built), then the us per call "
        "(generated vs Pinocchio codegen vs plain Pinocchio). "
        "Bench build: every "
        "dynamics function generated and compiled with the bench's flags (compile seconds summed over "
        "the functions, the largest gcc peak). User's pipeline: `roughgen generate --urdf` (the default "
        "functions) then `roughgen build --target host` in a fresh project with an empty object cache, "
        "wall seconds on this machine's cores and the peak memory of the build and its compilers.",
        "",
        "| robot | nv | M ops | M + b | forward dynamics | RNEA derivatives | C bytes | bench generate s "
        "| bench compile s | bench gcc peak MB | user's generate + build s | its peak MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in sorted(section["robots"].items(), key=lambda kv: kv[1].get("nv", 0)):
        if "quantities" not in r:
            lines.append(f"| {name} | {r.get('nv', '')} | skipped: {r.get('skipped', '')} |" + " |" * 9)
            continue
        q, refused = r["quantities"], r.get("refused_by_pinocchio", [])

        def cell(k: str, q: dict = q, refused: list = refused) -> str:
            if k in refused:
                return "Pinocchio 4.1 has none for mimic joints"
            if k not in q:
                return "not generated"
            x = q[k]
            cg, cg_us = (pb.codegen_ratio_cell(x), f"{x['codegen_ns'] / 1000:.2f}") if "codegen_ns" in x else ("-", "-")
            us = f"{x['generated_ns'] / 1000:.2f} vs {cg_us} vs {x['pinocchio_ns'] / 1000:.2f} us"
            return f"{cg} / {pb.ratio_cell(x)}, {us}"

        user = r.get("pipeline", {})
        user_cells = (
            f"{user['total_s']:.1f} | {max(user['generate_peak_mb'], user['build_peak_mb']):.0f}"
            if "total_s" in user
            else f"{user.get('failed', 'not measured')} |"
        )
        size = sum(c["c_bytes"] for c in r["compile"].values())
        kind = f"{r.get('base', 'floating')}" + (f", {r['mimic']} mimic" if r.get("mimic") else "")
        ops = r["compile"]["mass_matrix"]["ops"]
        lines.append(
            f"| {name} ({kind}) | {r['nv']} | {ops:,} | {cell('mass_matrix+bias_forces')} | "
            f"{cell('forward_dynamics')} | {cell('rnea_derivatives')} | {size:,} | {r['generate_s']:.1f} | "
            f"{r['compile_s']:.1f} | {r['gcc_peak_mb']:.0f} | {user_cells} |"
        )
    changed = {n: r["changes"] for n, r in section["robots"].items() if r.get("changes")}
    if changed:
        lines += ["", "Changes made to the copies of the URDFs (both sides read the changed copy):"]
        lines += [f"- {n}: {'; '.join(c)}" for n, c in sorted(changed.items())]
    if section.get("plot"):
        lines += ["", f"![time against nv]({section['plot']})"]
    return [*lines, ""]
