"""Shared fixtures: the six-track model, compiled host libraries, tool availability."""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from base import paths
from codegen.registry import load_model, model_names
from models.common.spec import ModelDef
from roughgen import checks
from runtime.host import host_library
from runtime.loader import Library

# copies of the project made by tests share the checkout's object cache (it is keyed by content)
os.environ.setdefault("ROUGHGEN_OBJ_CACHE", str(paths.build_dir() / "objects"))

CROSS = shutil.which("arm-none-eabi-gcc") is not None
QEMU = shutil.which("qemu-system-arm") is not None
needs_cross = pytest.mark.skipif(not CROSS, reason="arm-none-eabi-gcc not installed (make toolchain, as root)")
needs_qemu = pytest.mark.skipif(not (CROSS and QEMU), reason="arm-none-eabi-gcc or qemu-system-arm not installed")


def roughgen_in(cwd: Path, *args: str, timeout: float = 900, **env: str) -> subprocess.CompletedProcess:
    """``roughgen ARGS`` as a user types it in ``cwd``: the project found from the folder (no
    ``ROUGHGEN_ROOT`` unless given in ``env``), this checkout's roughgen."""
    environ = {k: v for k, v in os.environ.items() if k != "ROUGHGEN_ROOT"} | env
    environ["PYTHONPATH"] = str(ROOT)
    code = "import sys; from roughgen.cli import main; sys.exit(main())"
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, env=environ, capture_output=True, text=True, timeout=timeout
    )


def assert_close(actual, expected, *, rtol: float = 0.0, atol: float = 0.0, what: str = "") -> float:
    """Element-wise check with a message naming the worst entry; returns the max abs error."""
    a, b = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    err = np.abs(a - b)
    bound = atol + rtol * np.abs(b)
    if not np.all(err <= bound):
        k = np.unravel_index(np.argmax(err - bound), err.shape)
        raise AssertionError(f"{what}: |{a[k]} - {b[k]}| = {err[k]:.3e} > {bound[k]:.3e} at {k}")
    return float(err.max()) if err.size else 0.0


def record(name: str, data: dict) -> None:
    """Write measured figures to ``out/checks/<name>.json`` for the report."""
    folder = paths.out_dir() / "checks"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")


#: Every registered model; the generic checks run on each.
MODELS = model_names()


def _has_controller(name: str) -> bool:
    manifest = paths.generated_dir() / name / "manifest.json"
    return manifest.is_file() and bool(json.loads(manifest.read_text()).get("controllers"))


#: The models with a controller (a step to run on the target, a golden file).
CONTROLLED = [m for m in MODELS if _has_controller(m)]


@functools.cache
def model(name: str) -> ModelDef:
    return load_model(name)


#: The models whose target app runs a hand-written tick instead (``ModelDef.target_tick``).
TICKED = [m for m in MODELS if not _has_controller(m) and model(m).target_tick is not None]


@functools.cache
def library(name: str, precision: str = "double") -> Library:
    """The model's generated C, built for the host."""
    return host_library(name, precision)


def draw(name: str, fn_name: str, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Inputs for one call: the model's own sampler for the function, else standard normal ones."""
    return checks.draw(model(name), library(name), fn_name, rng)


@pytest.fixture(scope="session")
def sixtrack():
    return model("sixtrack")


@pytest.fixture(scope="session")
def lib_double() -> Library:
    return library("sixtrack", "double")


@pytest.fixture(scope="session")
def lib_single() -> Library:
    return library("sixtrack", "single")


ROOT = Path(__file__).resolve().parent.parent
#: The parts of the checkout a test copies to break or edit freely: roughgen's own code (what a generate
#: run imports) and the generated tree.
SOURCES = ("base", "models", "codegen", "generated", "runtime")


def copy_sources(dest: Path, parts: tuple[str, ...] = SOURCES) -> Path:
    """``parts`` of the checkout copied into ``dest`` (caches and staging leftovers aside); ``dest``."""
    for d in parts:
        shutil.copytree(ROOT / d, dest / d, ignore=shutil.ignore_patterns("__pycache__", ".staging-*"))
    return dest
