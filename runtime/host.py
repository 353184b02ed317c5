"""A model's generated C, built for the host when missing or stale, and loaded."""

from __future__ import annotations

from base import paths
from codegen.targets.host.build import build_host
from runtime.loader import Library


def host_library(model: str, precision: str = "double") -> Library:
    """The model's host library (``build/host/<precision>/lib<model>.so``), rebuilt if its sources or
    flags changed, loaded through its manifest."""
    return Library(build_host(model, precision), paths.generated_dir() / model / "manifest.json", precision)
