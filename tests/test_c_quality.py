"""Generated and runtime C: strict C99 on host and Cortex-M4F, clean symbols, real single precision, sanitizers."""

from __future__ import annotations

import json
import re
import subprocess

import pytest

from base import paths
from base.contract import LOOP_HEADER
from codegen.build import model_c_files, run
from codegen.contract_c import write_header
from codegen.targets import STRICT, cortex_m4, host
from codegen.targets.cortex_m4.build import build_cortex_m4
from roughgen.checks import sanitizer_fuzz
from tests.conftest import MODELS, model, needs_cross

FORBIDDEN = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "fopen", "sprintf", "snprintf"}
DOUBLE_LIBM = {
    "sin",
    "cos",
    "tan",
    "sqrt",
    "atan2",
    "exp",
    "log",
    "pow",
    "fabs",
    "fmax",
    "fmin",
    "floor",
    "asin",
    "acos",
    "atan",
    "tanh",
    "sinh",
    "cosh",
}
RUNTIME = [paths.runtime_c_dir() / "rg_loop.c"]
#: The symbol checks need no optimisation; the -O2 strict build is the host library every other test loads.
STRICT_O0 = [*STRICT, "-O0", "-fPIC"]


def nm(tool: str, obj) -> list[tuple[str, str]]:
    out = subprocess.run([tool, str(obj)], capture_output=True, text=True, check=True).stdout
    return [(m[0], m[1]) for m in re.findall(r"^\s*(?:[0-9a-f]+\s+)?([A-Za-z])\s+(\S+)$", out, flags=re.M)]


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", MODELS)
def test_host_objects_strict_and_prefixed(tmp_path, name, precision):
    single = ["-DROUGHGEN_SINGLE"] if precision == "single" else []
    for src in [*model_c_files(name), *RUNTIME, paths.runtime_c_dir() / "host" / "port.c"]:
        obj = tmp_path / (src.stem + ".o")
        run(
            [
                host.CC,
                *STRICT_O0,
                *single,
                f"-I{src.parent}",
                f"-I{paths.runtime_c_dir()}",
                f"-I{write_header(tmp_path / 'contract', LOOP_HEADER)}",
                f"-I{paths.generated_dir() / name}",
                "-c",
                str(src),
                "-o",
                str(obj),
            ]
        )
        if src.parent.name != name:
            continue
        syms = nm("nm", obj)
        exported = [s for t, s in syms if t.isupper() and t != "U"]
        prefix = "rg_" if src.stem.startswith("rg_") else f"{name}_"  # shared runtime C keeps its own prefix
        assert exported and all(s.startswith(prefix) for s in exported), exported
        undefined = {s for t, s in syms if t == "U"}
        assert not undefined & FORBIDDEN, undefined & FORBIDDEN


@needs_cross
@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", MODELS)
def test_cortex_m4_objects(name, precision):
    lib = build_cortex_m4(name, precision)
    syms = nm("arm-none-eabi-nm", lib)
    exported = [s for t, s in syms if t.isupper() and t != "U"]
    manifest = json.loads((paths.generated_dir() / name / "manifest.json").read_text())
    for step in (c["c_step"] for c in manifest["controllers"].values()):
        assert step in exported
    own = (f"{name}_", "rg_")  # the model's functions and the shared runtime C shipped with them
    assert all(s.startswith(own) for s in exported), [s for s in exported if not s.startswith(own)]
    undefined = {s for t, s in syms if t == "U"}
    assert not undefined & FORBIDDEN
    if precision == "single":  # real single precision: no soft-double helpers, no double libm
        assert not [s for s in undefined if s.startswith("__aeabi_d")], undefined
        assert not undefined & DOUBLE_LIBM, undefined & DOUBLE_LIBM
        assert {"sinf", "cosf", "sqrtf"} <= undefined
    else:
        assert "sin" in undefined  # the double build really is double


@needs_cross
def test_runtime_port_compiles_for_cortex_m4(tmp_path):
    for src in [*RUNTIME, *(paths.runtime_c_dir() / "cortex_m4").glob("*.c")]:
        run(
            [
                cortex_m4.CC,
                *cortex_m4.CFLAGS,
                f"-I{paths.runtime_c_dir()}",
                f"-I{write_header(tmp_path / 'contract', LOOP_HEADER)}",
                "-c",
                str(src),
                "-o",
                str(tmp_path / (src.stem + ".o")),
            ]
        )


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", MODELS)
def test_sanitizer_fuzz(tmp_path, name, precision):
    """Every function, every step and the target tick, 1,000 iterations of hostile inputs (the tick
    both solving on sampled inputs and falling back on hostile ones)."""
    assert sanitizer_fuzz(name, tmp_path, precision, iterations=1000, mdef=model(name)) >= 1000
