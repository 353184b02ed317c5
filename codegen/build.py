"""Compile generated models: host shared libraries and Cortex-M4F static libraries."""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from base import paths
from base.proc import BuildError, require, run
from codegen.objcache import compile_each
from codegen.targets import cortex_m4, host

TARGETS = ("host", "cortex-m4")
PRECISIONS = ("double", "single")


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


def _stamp(srcs: list[Path], cmd: list[str]) -> str:
    """What a library is built from: the command, the sources and the headers beside them."""
    h = hashlib.sha256(" ".join(cmd).encode())
    for p in [*srcs, *sorted(srcs[0].parent.glob("*.h"))]:
        h.update(p.read_bytes())
    return h.hexdigest()


def _jobs(cc: str, flags: list[str], srcs: list[Path], objs: list[Path]) -> list[tuple[str, list[str], Path, Path]]:
    return [(cc, flags, s, o) for s, o in zip(srcs, objs, strict=True)]


def _fresh(out: Path, stamp: str) -> bool:
    s = out.with_name(out.name + ".stamp")
    return out.is_file() and s.is_file() and s.read_text() == stamp


def _mark(out: Path, stamp: str) -> None:
    tmp = out.with_name(f"{out.name}.stamp.{os.getpid()}.tmp")  # a reader sees the old stamp or the new one
    tmp.write_text(stamp)
    tmp.replace(out.with_name(out.name + ".stamp"))


@dataclass
class _Pending:
    """One library to build: its file, the stamp that says it is fresh, its compiles and its link."""

    out: Path
    stamp: str
    compiles: list[tuple[str, list[str], Path, Path]]
    link: Callable[[], None]
    scratch: Path | None = None  # removed once built or failed


def _host(model: str, precision: str, extra: list[str] | None, out: Path | None) -> _Pending:
    srcs = model_c_files(model)
    out = out or paths.build_dir() / "host" / precision / f"lib{model}.so"
    return _shared(srcs, out, [*precision_flags(precision), *(extra or [])])


def _shared(srcs: list[Path], out: Path, extra: list[str]) -> _Pending:
    cc = require(host.CC)
    flags = [*host.CFLAGS, *extra, f"-I{srcs[0].parent}"]
    stamp = _stamp(srcs, [cc, *flags, *host.LDFLAGS])
    objdir = out.with_name(f"{out.stem}.objects.{os.getpid()}")
    objs = [objdir / (src.stem + ".o") for src in srcs]

    def link() -> None:
        # a name of this process's own: two processes building at once each rename a whole file
        tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
        run([cc, *map(str, objs), "-o", str(tmp), *host.LDFLAGS])
        tmp.replace(out)

    return _Pending(out, stamp, _jobs(cc, flags, srcs, objs), link, objdir)


def _cortex_m4(model: str, precision: str) -> _Pending:
    srcs = model_c_files(model)
    cc = require(cortex_m4.CC)
    ar = require("arm-none-eabi-ar")
    outdir = paths.build_dir() / "cortex-m4" / precision / model
    lib = outdir.parent / f"lib{model}.a"
    flags = [*cortex_m4.CFLAGS, *precision_flags(precision), f"-I{srcs[0].parent}"]
    stamp = _stamp(srcs, [cc, *flags])
    objs = [outdir / (src.stem + ".o") for src in srcs]

    def link() -> None:  # archived under a name of this process's own, then renamed: never half a library
        tmp = lib.with_name(f"{lib.name}.{os.getpid()}.tmp")
        tmp.unlink(missing_ok=True)
        run([ar, "rcs", str(tmp), *map(str, objs)])
        tmp.replace(lib)

    return _Pending(lib, stamp, _jobs(cc, flags, srcs, objs), link)


def _build(pending: list[_Pending], progress: Callable[[str], None] | None = None) -> list[Path]:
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


def build_host(model: str, precision: str = "double", extra: list[str] | None = None, out: Path | None = None) -> Path:
    """``build/host/<precision>/lib<model>.so`` (rebuilt only when sources or flags change).

    Each source is compiled on its own, in parallel and through the object cache
    (:mod:`codegen.objcache`), then the objects are linked.
    """
    return _build([_host(model, precision, extra, out)])[0]


def build_shared(srcs: list[Path], out: Path) -> Path:
    """A host shared library of hand-written C sources (the simulations' kernels) at ``out``, with the
    generated libraries' flags, rebuilt only when a source, a header beside them or a flag changes."""
    return _build([_shared(srcs, out, [])])[0]


def build_cortex_m4(model: str, precision: str = "single") -> Path:
    """``build/cortex-m4/<precision>/lib<model>.a``: one object per function (compiled in parallel, through
    the object cache), archived."""
    return _build([_cortex_m4(model, precision)])[0]


def build(model: str, target: str = "host", precision: str = "double") -> Path:
    return build_models([model], target, precision)[0]


def build_models(
    models: list[str], target: str = "host", precision: str = "double", progress: Callable[[str], None] | None = None
) -> list[Path]:
    """Each model's library for ``target``. The stale models' sources are compiled together, longest
    first, so the biped's long QP source starts at once instead of after the other models."""
    precision_flags(precision)  # an unknown precision fails before anything is compiled
    if target == "host":
        return _build([_host(m, precision, None, None) for m in models], progress)
    if target == "cortex-m4":
        return _build([_cortex_m4(m, precision) for m in models], progress)
    raise BuildError(f"unknown target '{target}' (choose from {', '.join(TARGETS)})")
