"""``roughgen run-target``: golden vectors on QEMU mps2-an386 vs the host double build."""

from __future__ import annotations

import json
import re
import struct
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from base import paths
from base.contract import MODEL_STATUSES
from codegen.build import BuildError, precision_flags, require, run
from codegen.objcache import compile_many
from codegen.registry import load_model
from codegen.targets import cortex_m4, host
from codegen.targets.cortex_m4.deploy import deploy

QEMU_TIMEOUT_S = 300


def qemu_cmd(elf: Path) -> list[str]:
    """QEMU mps2-an386 running ``elf`` (see ``cortex_m4.QEMU_ARGS``)."""
    return [require(cortex_m4.QEMU), *cortex_m4.QEMU_ARGS, "-kernel", str(elf)]


def parse_output(text: str) -> dict:
    """Per-tick statuses, cycle counts and outputs (decoded from IEEE bits), plus the summary line.

    A tick's ``P`` line (a tick with a probe or counters) adds its ``probe_cycles`` and ``counters``."""
    ticks: list[dict] = []
    summary: dict[str, int] = {}
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "P" and ticks and int(parts[1]) == len(ticks) - 1:
            ticks[-1]["probe_cycles"] = int(parts[2])
            ticks[-1]["counters"] = [int(w) for w in parts[3:]]
        elif parts and parts[0] == "O":
            words = parts[4:]
            fmt, width = ("<f", 8) if len(words[0]) == 8 else ("<d", 16)
            vals = [struct.unpack(fmt, int(w, 16).to_bytes(width // 2, "little"))[0] for w in words]
            ticks.append({"status": int(parts[2]), "cycles": int(parts[3]), "out": np.array(vals)})
        elif parts and parts[0] == "S":
            summary = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}
    if not summary:
        raise BuildError("target output has no summary line: the program did not finish")
    return {"ticks": ticks, "summary": summary}


def status_counts(ticks: list[dict]) -> dict[str, int]:
    """Ticks per status, named as the contract names them (``bad_input``); ``own``: any other code (a
    hand-written tick's own, from :data:`base.contract.FIRST_OWN_STATUS`)."""
    named = {s.value: s.label.replace(" ", "_") for s in MODEL_STATUSES}
    counts = dict.fromkeys([*named.values(), "own"], 0)
    for t in ticks:
        counts[named.get(t["status"], "own")] += 1
    return counts


def host_app(project: Path) -> Path:
    """Build the deploy folder's app natively in double precision with the host port.

    The flags are the host library's (``-fPIC`` included), so the generated sources come from the
    object cache when the host library was built from the same code.
    """
    srcs = [
        *sorted((project / "generated").glob("*.c")),
        project / "runtime" / "rg_loop.c",
        paths.runtime_c_dir() / "host" / "port.c",
        project / "app" / "main.c",
    ]
    cc = require(host.CC)
    flags = [*host.CFLAGS, *_includes(project)]
    objdir = project / "build-host"
    objs = [objdir / f"{src.parent.name}_{src.stem}.o" for src in srcs]
    compile_many(cc, flags, list(zip(srcs, objs, strict=True)))
    exe = objdir / "app"
    run([cc, *map(str, objs), "-o", str(exe), "-lm"])
    return exe


def _includes(project: Path) -> list[str]:
    """The deploy folder's include path, as its Makefile gives it."""
    return [f"-I{project / d}" for d in ("generated", "runtime", "app")]


def cross_flags(project: Path, precision: str) -> list[str]:
    """The flags the deploy folder's Makefile compiles its sources with (``Makefile.jinja``)."""
    return [*cortex_m4.APP_CFLAGS, *_includes(project), *precision_flags(precision)]


def seed_cross_objects(project: Path, precision: str) -> int:
    """Put the generated sources' objects where the project's Makefile builds them, compiled with its
    exact flags (or taken from the object cache), so ``make`` compiles only the runtime, port and app.
    Returns how many came from the cache."""
    cc = require(cortex_m4.CC)
    flags = cross_flags(project, precision)
    srcs = sorted((project / "generated").glob("*.c"))
    return compile_many(cc, flags, [(src, project / "build" / "generated" / f"{src.stem}.o") for src in srcs])


def _size(elf: Path) -> tuple[int, int]:
    out = subprocess.run(
        [require("arm-none-eabi-size"), "-A", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    sec = {m[0]: int(m[1]) for m in re.findall(r"^(\.\w+)\s+(\d+)", out, flags=re.M)}
    flash = sec.get(".isr_vector", 0) + sec.get(".text", 0) + sec.get(".ARM.exidx", 0) + sec.get(".data", 0)
    ram = sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".stack", 0)
    return flash, ram


def compare(target: dict, ref: dict) -> dict:
    """Worst element-wise relative error over the ticks whose statuses agree (statuses compared too).

    Each output element is measured against ``max(|ref|, its median |ref| over the ticks)``: relative,
    except where a value cancels to far below its usual size, which is measured against that size.
    Outputs of very different sizes (an angle beside a stiffness in N/rad) are each held to their own.
    """
    pairs, mismatched = [], 0
    for t, r in zip(target["ticks"], ref["ticks"], strict=True):
        if t["status"] != r["status"]:
            mismatched += 1
            continue
        pairs.append((t["out"], r["out"]))
    if not pairs:
        return {"max_rel_err": float("nan"), "status_mismatches": mismatched}
    got, want = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    scale = np.maximum(np.abs(want), np.maximum(np.nanmedian(np.abs(want), axis=0), 1e-30))
    err = np.abs(got - want) / scale
    err[np.isnan(got) & np.isnan(want)] = 0.0  # the same NaN on both sides (a NaN input passed through)
    return {"max_rel_err": float(np.max(np.where(np.isnan(err), np.inf, err))), "status_mismatches": mismatched}


def _spread(values: list[float]) -> dict:
    if not values:
        return {}
    a = np.asarray(values, dtype=float)
    return {"median": round(float(np.median(a))), "mean": round(float(np.mean(a))), "max": round(float(a.max()))}


def replayed(
    target: dict, ref: dict, first: int, insn_per_cycle: float, counters: tuple[str, ...], parts: tuple[str, ...] = ()
) -> dict:
    """The replayed ticks' figures (from tick ``first`` on): instructions per tick, per probe and per
    timed part (``parts``, printed after the counters, in their order, then ``rest``: what the tick
    spends outside them and the probe, tick by tick), the counters, statuses and the error against the
    host, over the ticks whose status is 0."""
    t_ticks, r_ticks = target["ticks"][first:], ref["ticks"][first:]
    ok = [t for t in t_ticks if t["status"] == 0]
    out: dict = {
        "ticks": len(t_ticks),
        "ok": len(ok),
        **compare({"ticks": t_ticks}, {"ticks": r_ticks}),
        "instr_per_tick": _spread([t["cycles"] * insn_per_cycle for t in ok]),
    }
    probes = [t["probe_cycles"] * insn_per_cycle for t in ok if "probe_cycles" in t]
    if probes:
        out["probe_instr"] = _spread(probes)
    out["counters"] = {
        name: _spread([t["counters"][i] for t in ok if len(t.get("counters", ())) > i])
        for i, name in enumerate(counters)
    }
    if parts:
        timed = [t for t in ok if len(t.get("counters", ())) == len(counters) + len(parts) and "probe_cycles" in t]
        cycles = np.array([t["counters"][len(counters) :] for t in timed], dtype=float).reshape(-1, len(parts))
        rest = np.array([t["cycles"] - t["probe_cycles"] for t in timed], dtype=float) - cycles.sum(axis=1)
        spreads = [(name, cycles[:, j]) for j, name in enumerate(parts)] + [("rest", rest)]
        out["parts_instr"] = [{"part": name, **_spread(list(c * insn_per_cycle))} for name, c in spreads]
    return out


def run_target(
    model: str,
    vectors: int = 50,
    precision: str = "single",
    progress=lambda s: None,
    replay: list[dict[str, np.ndarray]] | None = None,
    function: str | None = None,
) -> dict:
    """Deploy, cross-build, run under QEMU, run the host double build, compare; writes report.json.

    ``replay``: logged inputs of consecutive ticks of a run, run after the golden vectors from a fresh
    start; the report's ``replay`` holds their figures (instructions per warm tick). ``function``: one
    of the model's generated functions, run on its own golden vectors instead of the step (its report
    in ``deploy/<model>-<function>``, its instructions per call as ``instr_per_step``)."""
    outdir = paths.out_dir() / "deploy" / (model if function is None else f"{model}-{function}")
    replay = list(replay or [])
    more = f" and {len(replay)} replayed ticks" if replay else ""
    what = f"{function}: " if function else ""
    progress(f"deploying {model} ({what}{vectors} golden vectors{more}) to {outdir / 'project'}")
    mdef = load_model(model)  # built once (the biped's takes seconds), for the deploy and the report
    tick = None if function is not None else mdef.target_tick
    project = deploy(
        model, outdir / "project", precision=precision, n_vectors=vectors, replay=replay, mdef=mdef, function=function
    )
    progress("cross-compiling with arm-none-eabi-gcc (and the host double build beside it)")
    with ThreadPoolExecutor(max_workers=1) as pool:  # the two builds share nothing but the sources
        host_build = pool.submit(host_app, project)
        seed_cross_objects(project, precision)
        run(["make", "-s", "-j2", "-C", str(project), f"PRECISION={precision}", "app.elf"])
        host_exe = host_build.result()
    elf = project / "app.elf"
    progress("running under qemu-system-arm -M mps2-an386 -icount shift=0")
    proc = subprocess.run(
        qemu_cmd(elf), capture_output=True, text=True, timeout=QEMU_TIMEOUT_S, stdin=subprocess.DEVNULL
    )
    if proc.returncode != 0:
        raise BuildError(f"QEMU run failed (exit {proc.returncode}): {proc.stderr.strip()[:200]}")
    target = parse_output(proc.stdout + proc.stderr)  # QEMU writes semihosting output to stderr
    progress("running the host double build of the same program")
    ref_proc = subprocess.run([str(host_exe)], capture_output=True, text=True, timeout=60, check=True)
    ref = parse_output(ref_proc.stdout)
    s = target["summary"]
    insn_per_cycle = s["calib_insns"] / s["calib_cycles"]
    cold = {"ticks": target["ticks"][:vectors]}
    ok_ticks = [t for t in cold["ticks"] if t["status"] == 0]
    flash, ram = _size(elf)
    report = {
        "model": model,
        **({"function": function} if function is not None else {}),
        "precision": precision,
        "machine": cortex_m4.MACHINE,
        "vectors": vectors,
        **compare(cold, {"ticks": ref["ticks"][:vectors]}),
        "flash_bytes": flash,
        "ram_bytes": ram,
        "instr_per_step": round(sum(t["cycles"] for t in ok_ticks) / max(len(ok_ticks), 1) * insn_per_cycle),
        "instr_per_systick": insn_per_cycle,
        "statuses_target": status_counts(cold["ticks"]),
        "deadline_misses": s["misses"],
    }
    if replay:
        counters = tick.counters if tick is not None else ()
        parts = tuple(name for name, _ in tick.parts) if tick is not None else ()
        report["replay"] = replayed(target, ref, vectors, insn_per_cycle, counters, parts)
        if tick is not None and tick.probe is not None:
            report["replay"]["probe"], report["replay"]["rest"] = tick.probe.what, tick.probe.rest
    (outdir / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    return report
