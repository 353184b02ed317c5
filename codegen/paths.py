"""Where things live: the project root and its standard folders."""

from __future__ import annotations

import os
from pathlib import Path


def root() -> Path:
    """Project root: ``$ROUGHGEN_ROOT`` if set, else the checkout this package lives in."""
    env = os.environ.get("ROUGHGEN_ROOT")
    return Path(env).resolve() if env else Path(__file__).resolve().parent.parent


def generated_dir() -> Path:
    return root() / "generated"


def build_dir() -> Path:
    return root() / "build"


def out_dir() -> Path:
    return root() / "out"


def runtime_c_dir() -> Path:
    return root() / "runtime" / "c"
