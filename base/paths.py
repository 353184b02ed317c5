"""Where things live: the project in use (:mod:`base.project`) and the roughgen installation."""

from __future__ import annotations

from pathlib import Path

from base.project import INSTALL, Project, current


def project() -> Project:
    return current()


def root() -> Path:
    """The project's folder: ``$ROUGHGEN_ROOT``, the nearest ``roughgen.toml`` above, or the checkout."""
    return current().root


def install_root() -> Path:
    """The roughgen installation: the generator, its templates, the runtime C, the shared model code."""
    return INSTALL


def generated_dir() -> Path:
    return current().generated


def build_dir() -> Path:
    return current().build


def out_dir() -> Path:
    return current().out


def runtime_c_dir() -> Path:
    return INSTALL / "runtime" / "c"
