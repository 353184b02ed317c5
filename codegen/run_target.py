"""``roughgen run-target``: golden vectors on QEMU mps2-an386 vs the host double build."""

from __future__ import annotations

import json
import re
import struct
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from codegen import paths
from codegen.build import BuildError, precision_flags, require, run
from codegen.deploy import deploy
from codegen.objcache import compile_many
from codegen.targets import cortex_m4, host

QEMU_TIMEOUT_S = 300


def qemu_cmd(elf: Path) -> list[str]:
    """QEMU mps2-an386 running ``elf`` (see ``cortex_m4.QEMU_ARGS``)."""
    return [require(cortex_m4.QEMU), *cortex_m4.QEMU_ARGS, "-kernel", str(elf)]


def parse_output(text: str) -> dict:
    """Per-tick statuses, cycle counts and outputs (decoded from IEEE bits), plus the summary line."""
    ticks, summary = [], {}
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "O":
            words = parts[4:]
            fmt, width = ("<f", 8) if len(words[0]) == 8 else ("<d", 16)
            vals = [struct.unpack(fmt, int(w, 16).to_bytes(width // 2, "little"))[0] for w in words]
            ticks.append({"status": int(parts[2]), "cycles": int(parts[3]), "out": np.array(vals)})
        elif parts and parts[0] == "S":
            summary = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}
    if not summary:
        raise BuildError("target output has no summary line: the program did not finish")
    return {"ticks": ticks, "summary": summary}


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
    return [*cortex_m4.CFLAGS, *_includes(project), *precision_flags(precision)]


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
    scale = np.maximum(np.abs(want), np.maximum(np.median(np.abs(want), axis=0), 1e-30))
    return {"max_rel_err": float(np.max(np.abs(got - want) / scale)), "status_mismatches": mismatched}


def run_target(model: str, vectors: int = 50, precision: str = "single", progress=lambda s: None) -> dict:
    """Deploy, cross-build, run under QEMU, run the host double build, compare; writes report.json."""
    outdir = paths.out_dir() / "deploy" / model
    progress(f"deploying {model} ({vectors} golden vectors) to {outdir / 'project'}")
    project = deploy(model, outdir / "project", precision=precision, n_vectors=vectors)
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
    ok_ticks = [t for t in target["ticks"] if t["status"] == 0]
    flash, ram = _size(elf)
    report = {
        "model": model,
        "precision": precision,
        "machine": cortex_m4.MACHINE,
        "vectors": vectors,
        **compare(target, ref),
        "flash_bytes": flash,
        "ram_bytes": ram,
        "instr_per_step": round(s["step_cycles"] / max(len(ok_ticks), 1) * insn_per_cycle),
        "instr_per_systick": insn_per_cycle,
        "statuses_target": {"ok": s["ok"], "bad_input": s["bad_input"], "bad_output": s["bad_output"]},
        "deadline_misses": s["misses"],
    }
    (outdir / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    return report
