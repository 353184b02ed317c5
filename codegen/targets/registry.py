"""The targets roughgen builds for, by name: one line per target."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from base.errors import UnknownNameError
from codegen.build import build_pending, precision_flags
from codegen.targets.cortex_m4 import target as cortex_m4
from codegen.targets.host import target as host
from codegen.targets.target import Target

TARGETS: dict[str, Target] = {t.name: t for t in (host.TARGET, cortex_m4.TARGET)}


def target(name: str) -> Target:
    if name not in TARGETS:
        raise UnknownNameError(f"unknown target '{name}' (choose from {', '.join(TARGETS)})")
    return TARGETS[name]


def build_models(
    models: list[str],
    target_name: str = "host",
    precision: str = "double",
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Each model's library for the target. The stale models' sources are compiled together, longest
    first, so the biped's long QP source starts at once instead of after the other models."""
    precision_flags(precision)  # an unknown precision fails before anything is compiled
    t = target(target_name)
    return build_pending([t.library(m, precision) for m in models], progress)


def build(model: str, target_name: str = "host", precision: str = "double") -> Path:
    return build_models([model], target_name, precision)[0]
