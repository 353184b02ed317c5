"""Compiling generated models: what every target's build shares (the sources, the precision flags,
the stamp that says a library is fresh, one parallel compile through the object cache).

Each target says how its library is made (:mod:`codegen.targets`): a :class:`Pending` of compiles and a
link, which :func:`build_pending` runs with the other stale ones.
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from base import paths
from base.owned import write_file
from base.proc import BuildError, require, run
from codegen.objcache import compile_each

PRECISIONS = ("double", "single")

__all__ = ["BuildError", "Pending", "build_pending", "precision_flags", "require", "run"]


def model_c_files(model: str) -> list[Path]:
    folder = paths.generated_dir() / model
    files = sorted(folder.glob("*.c"))
    if not files:
        raise BuildError(f"no generated C for '{model}' in {folder}: run `roughgen generate {model}`")
    return files


def precision_flags(precision: str) -> list[str]:
    if precision not in PRECISIONS:
        raise BuildError(f"unknown precision '{precision}' (choose from {', '.join(PRECISIONS)})")
    return ["-DROUGHGEN_SINGLE"] if precision == "single" else []


def source_stamp(srcs: list[Path], cmd: list[str]) -> str:
    """What a library is built from: the command, the sources and the headers beside them."""
    h = hashlib.sha256(" ".join(cmd).encode())
    for p in [*srcs, *sorted(srcs[0].parent.glob("*.h"))]:
        h.update(p.read_bytes())
    return h.hexdigest()


def compile_jobs(
    cc: str, flags: list[str], srcs: list[Path], objs: list[Path]
) -> list[tuple[str, list[str], Path, Path]]:
    return [(cc, flags, s, o) for s, o in zip(srcs, objs, strict=True)]


def _fresh(out: Path, stamp: str) -> bool:
    s = out.with_name(out.name + ".stamp")
    return out.is_file() and s.is_file() and s.read_text() == stamp


def _mark(out: Path, stamp: str) -> None:
    write_file(out.with_name(out.name + ".stamp"), stamp)  # a reader sees the old stamp or the new one


@dataclass
class Pending:
    """One library to build: its file, the stamp that says it is fresh, its compiles and its link."""

    out: Path
    stamp: str
    compiles: list[tuple[str, list[str], Path, Path]]
    link: Callable[[], None]
    scratch: Path | None = None  # removed once built or failed

    def fresh(self) -> bool:
        """Whether the library is built from the sources and command it would be built from now."""
        return _fresh(self.out, self.stamp)


def build_pending(pending: list[Pending], progress: Callable[[str], None] | None = None) -> list[Path]:
    """Every stale library of ``pending``: all their sources in one parallel compile (longest first,
    through the object cache; ``progress`` hears each compile), then each link."""
    todo = [p for p in pending if not _fresh(p.out, p.stamp)]
    try:
        for p in todo:
            p.out.parent.mkdir(parents=True, exist_ok=True)
        compile_each([c for p in todo for c in p.compiles], progress)
        for p in todo:
            p.link()
            _mark(p.out, p.stamp)
    finally:
        for p in todo:
            if p.scratch is not None:
                shutil.rmtree(p.scratch, ignore_errors=True)
    return [p.out for p in pending]
