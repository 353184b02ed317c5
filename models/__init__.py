"""Symbolic robot models. Each sub-package exposes ``NAME`` and ``load() -> ModelDef``.

A folder ``models/<name>/`` holding only ``model.urdf`` (and ``frames.toml``) is a URDF model: its
dynamics come from the URDF alone (:mod:`models.common.urdf_model`).
"""

from __future__ import annotations

import importlib
from pathlib import Path

from models.common.spec import ModelDef

HERE = Path(__file__).resolve().parent
URDF_PREFIX = "urdf:"

#: Registered models: name -> module path (or ``urdf:`` for a URDF model). ``list`` and ``generate`` read this.
REGISTRY: dict[str, str] = {
    "sixtrack": "models.sixtrack",
    "rover": "models.rover",
    "biped": "models.biped",
}


def refresh() -> None:
    """Add the URDF models found under ``models/`` to :data:`REGISTRY`."""
    from models.common.urdf_model import URDF_FILE

    for folder in sorted(HERE.iterdir()):
        if folder.name.startswith((".", "_")):  # half-written folders and caches
            continue
        if (folder / URDF_FILE).is_file() and not (folder / "__init__.py").exists():
            REGISTRY[folder.name] = URDF_PREFIX + folder.name


def load_model(name: str) -> ModelDef:
    """Build the named model's CasADi functions from its data files."""
    if name not in REGISTRY:
        known = ", ".join(sorted(REGISTRY))
        raise KeyError(f"unknown model '{name}' (known: {known})")
    if REGISTRY[name].startswith(URDF_PREFIX):
        from models.common.urdf_model import load

        return load(HERE / name)
    module = importlib.import_module(REGISTRY[name])
    model: ModelDef = module.load()
    return model


refresh()
