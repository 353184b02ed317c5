"""Native build steps of the benches: each run once per command and inputs (a stamp beside its output
records both, and what the run cost: wall seconds and the peak memory of the tool and its children).

Used by the Pinocchio harness (:mod:`bench.pinocchio`) and Pinocchio's generated code
(:mod:`bench.pinocchio_codegen`), whose compiles take minutes and gigabytes and so are not repeated.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from base import paths
from base.owned import staged_file
from codegen.build import BuildError, require
from codegen.build import run as run_tool
from codegen.targets import STRICT, host

HERE = Path(__file__).resolve().parent
PEAK_SOURCE = HERE / "peak.c"


@dataclass(frozen=True)
class Skip:
    """Why the Pinocchio row cannot be measured."""

    reason: str


@dataclass(frozen=True)
class SDK:
    """Pinocchio's C++ headers, boost's serialization library and Eigen's headers."""

    prefix: Path
    eigen: Path
    defines: tuple[str, ...]
    version: str

    @property
    def libdir(self) -> Path:
        return self.prefix / "lib"

    def cxx_flags(self) -> list[str]:
        """What a translation unit including Pinocchio's headers needs: its definitions and include paths."""
        return [*(f"-D{d}" for d in self.defines), f"-I{self.prefix / 'include'}", f"-I{self.eigen}"]

    def describe(self) -> dict[str, str]:
        return {"prefix": str(self.prefix), "eigen": str(self.eigen), "version": self.version}


def write_changed(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` unless it holds it already (its time, which the build steps do not
    read but a user's tools may, then stays)."""
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    return path


def run_json(cmd: list[str], error: type[Exception]) -> dict:
    """Run a harness that prints one JSON object; a non-zero exit raises ``error`` with its stderr."""
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise error(f"{cmd[0]} exited with {proc.returncode}: {proc.stderr.strip()}")
    return dict(json.loads(proc.stdout))


class NotBuiltError(RuntimeError):
    """A build step is out of date and compiling was not allowed."""


def peak_tool() -> Path:
    """``build/bench/peak``, compiled from ``bench/peak.c`` when missing or older than its source."""
    exe = paths.build_dir() / "bench" / "peak"
    if not exe.is_file() or exe.stat().st_mtime < PEAK_SOURCE.stat().st_mtime:
        with staged_file(exe) as tmp:
            run_tool([require(host.CC), *STRICT, "-O2", str(PEAK_SOURCE), "-o", str(tmp)])
    return exe


def measured(
    cmd: list[str], cwd: Path | None = None, env: dict[str, str] | None = None
) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run ``cmd``: its result, wall seconds and peak resident memory in MB, of it and what it waited for
    (gcc's cc1), spawned through :func:`peak_tool` so that this process's own memory is not counted."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "peak"
        t0 = time.perf_counter()
        proc = subprocess.run(
            [str(peak_tool()), str(report), *cmd],
            capture_output=True,
            text=True,
            stdin=subprocess.DEVNULL,
            cwd=cwd,
            env=env,
        )
        seconds = time.perf_counter() - t0
        peak = int(report.read_text()) / 1024 if report.is_file() else 0.0
    return subprocess.CompletedProcess(cmd, proc.returncode, proc.stdout, proc.stderr), seconds, peak


def step(
    cmd: list[str], inputs: list[Path], out: Path, may_compile: bool = True, say: str = ""
) -> dict[str, float] | None:
    """Run ``cmd`` (which writes ``out``) unless ``out`` is there from the same command and inputs; with
    ``may_compile`` False an out-of-date step raises :class:`NotBuiltError` instead. Returns the run's
    seconds and peak MB (as recorded when it last ran). ``say``: printed (stderr) before it runs."""
    h = hashlib.sha256("\0".join(cmd).encode())
    for f in inputs:
        h.update(f.read_bytes())
    stamp = out.with_name(out.name + ".stamp")
    if out.is_file() and stamp.is_file():
        try:
            recorded = json.loads(stamp.read_text())
        except json.JSONDecodeError:
            recorded = {}
        if isinstance(recorded, dict) and recorded.get("hash") == h.hexdigest():
            return recorded.get("cost")
    if not may_compile:
        raise NotBuiltError(out.name)
    if say:
        print(say, file=sys.stderr, flush=True)
    proc, seconds, peak = measured(cmd)
    if proc.returncode != 0:
        errors = [ln for ln in (proc.stderr or proc.stdout).splitlines() if "error" in ln] or (
            proc.stderr or proc.stdout or "no output"
        ).splitlines()
        raise BuildError(f"{Path(cmd[0]).name} failed on {out.name}: {errors[0].strip()}")
    cost = {"seconds": round(seconds, 3), "peak_mb": round(peak, 1)}
    stamp.write_text(json.dumps({"hash": h.hexdigest(), "cost": cost}))
    return cost
