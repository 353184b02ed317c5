"""Sanitizer fuzzing of a generated model: every function, thousands of hostile inputs.

Reusable by every model: the harness is rendered from the manifest, so a new
model plugs in with no code of its own.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from codegen import paths
from codegen.build import require, run
from codegen.generate import read_manifest
from codegen.render import render
from codegen.targets import STRICT, host

#: -O0: sanitizers see every access as written, and the large generated kernels compile four times faster.
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O0"]


def build_fuzzer(model: str, out_dir: Path, iterations: int, seed: int = 1, precision: str = "double") -> Path:
    """Render the harness for ``model`` and compile it with ASan and UBSan."""
    manifest = read_manifest(model)
    if manifest is None:
        raise RuntimeError(f"model '{model}' is not generated")
    out_dir.mkdir(parents=True, exist_ok=True)
    src = out_dir / "fuzz.c"
    src.write_text(
        render(
            "host/fuzz.c.jinja",
            model=model,
            seed=seed,
            iterations=iterations,
            functions=[m["c_name"] for m in manifest["functions"].values()],
            controllers=[m["c_step"][: -len("_step")] for m in manifest["controllers"].values()],
        )
    )
    gen = paths.generated_dir() / model
    exe = out_dir / "fuzz"
    single = ["-DROUGHGEN_SINGLE"] if precision == "single" else []
    run(
        [
            require(host.CC),
            *STRICT,
            *single,
            *SANITIZE,
            f"-I{gen}",
            str(src),
            *map(str, sorted(gen.glob("*.c"))),
            "-o",
            str(exe),
            "-lm",
        ]
    )
    return exe


def run_fuzzer(exe: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, ASAN_OPTIONS="abort_on_error=1:detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1")
    return subprocess.run([str(exe)], capture_output=True, text=True, env=env, timeout=600)
