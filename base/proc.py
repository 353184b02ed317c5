"""Running the toolchain: finding a tool, running it, one error that says which tool failed and why."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from base.errors import RoughgenError


class BuildError(RoughgenError, RuntimeError):
    """A compiler is missing or rejected the code; the message says which and why."""


def require(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        hint = " (install gcc-arm-none-eabi libnewlib-arm-none-eabi)" if "arm-none-eabi" in tool else ""
        raise BuildError(f"'{tool}' not found on PATH{hint}")
    return path


def run(cmd: list[str], cwd: Path | None = None) -> None:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        first = (proc.stderr or proc.stdout).strip().splitlines()
        raise BuildError(f"{Path(cmd[0]).name} failed: {first[0] if first else 'no output'}\n{proc.stderr}")
