"""The Cortex-M4F's build: a static library per model, one object per function."""

from __future__ import annotations

from pathlib import Path

from base import paths
from base.owned import staged_file
from base.proc import require, run
from codegen.build import Pending, build_pending, compile_jobs, model_c_files, precision_flags, source_stamp
from codegen.targets import cortex_m4


def m4_library(model: str, precision: str) -> Pending:
    srcs = model_c_files(model)
    cc = require(cortex_m4.CC)
    ar = require("arm-none-eabi-ar")
    outdir = paths.build_dir() / "cortex-m4" / precision / model
    lib = outdir.parent / f"lib{model}.a"
    flags = [*cortex_m4.CFLAGS, *precision_flags(precision), f"-I{srcs[0].parent}"]
    stamp = source_stamp(srcs, [cc, *flags])
    objs = [outdir / (src.stem + ".o") for src in srcs]

    def link() -> None:  # archived under a name of this process's own, then renamed: never half a library
        with staged_file(lib) as tmp:
            run([ar, "rcs", str(tmp), *map(str, objs)])

    return Pending(lib, stamp, compile_jobs(cc, flags, srcs, objs), link)


def build_cortex_m4(model: str, precision: str = "single") -> Path:
    """``build/cortex-m4/<precision>/lib<model>.a``: one object per function (compiled in parallel, through
    the object cache), archived."""
    return build_pending([m4_library(model, precision)])[0]
