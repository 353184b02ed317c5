"""The host's builds: a shared library per model (what the loader opens), and of any C sources."""

from __future__ import annotations

import os
from pathlib import Path

from base import paths
from base.owned import staged_file
from base.proc import require, run
from codegen.build import Pending, build_pending, compile_jobs, model_c_files, precision_flags, source_stamp
from codegen.targets import host


def host_library(model: str, precision: str, extra: list[str] | None = None, out: Path | None = None) -> Pending:
    """``build/host/<precision>/lib<model>.so`` (``out`` elsewhere), with ``extra`` flags."""
    out = out or paths.build_dir() / "host" / precision / f"lib{model}.so"
    return shared_library(model_c_files(model), out, [*precision_flags(precision), *(extra or [])])


def shared_library(srcs: list[Path], out: Path, extra: list[str]) -> Pending:
    cc = require(host.CC)
    flags = [*host.CFLAGS, *extra, f"-I{srcs[0].parent}"]
    stamp = source_stamp(srcs, [cc, *flags, *host.LDFLAGS])
    objdir = out.with_name(f"{out.stem}.objects.{os.getpid()}")
    objs = [objdir / (src.stem + ".o") for src in srcs]

    def link() -> None:  # two processes building at once each rename a whole file in
        with staged_file(out) as tmp:
            run([cc, *map(str, objs), "-o", str(tmp), *host.LDFLAGS])

    return Pending(out, stamp, compile_jobs(cc, flags, srcs, objs), link, objdir)


def build_host(model: str, precision: str = "double", extra: list[str] | None = None, out: Path | None = None) -> Path:
    """``build/host/<precision>/lib<model>.so`` (rebuilt only when sources or flags change).

    Each source is compiled on its own, in parallel and through the object cache
    (:mod:`codegen.objcache`), then the objects are linked.
    """
    return build_pending([host_library(model, precision, extra, out)])[0]


def build_shared(srcs: list[Path], out: Path) -> Path:
    """A host shared library of hand-written C sources (the simulations' kernels) at ``out``, with the
    generated libraries' flags, rebuilt only when a source, a header beside them or a flag changes."""
    return build_pending([shared_library(srcs, out, [])])[0]
