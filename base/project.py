"""Where a project lives: its ``roughgen.toml``, its models folder and its outputs.

A project is a folder holding ``roughgen.toml``::

    [project]
    name = "my-robots"
    models = "models"        # model packages (``load() -> ModelDef``) and URDF folders
    generated = "generated"  # the generated C, one folder per model
    build = "build"          # compiled libraries and objects
    out = "out"              # reports, runs, deploy folders

Every key is optional (these are the defaults); paths are relative to the project folder. The
project in use is ``$ROUGHGEN_ROOT`` if set, else the nearest folder at or above the current one
holding ``roughgen.toml``, else the roughgen checkout itself (which is a project too, with the
three shipped robots in its ``models/``).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from base.errors import RoughgenError

PROJECT_FILE = "roughgen.toml"
#: The roughgen installation: its shared model code, runtime C and generator.
INSTALL = Path(__file__).resolve().parents[1]
_KEYS = ("name", "models", "generated", "build", "out")


class ProjectError(RoughgenError, ValueError):
    """A ``roughgen.toml`` that cannot be read, named by its path and key."""


@dataclass(frozen=True)
class Project:
    """A project's folders (absolute)."""

    root: Path
    name: str
    models: Path
    generated: Path
    build: Path
    out: Path

    @property
    def is_install(self) -> bool:
        """The roughgen checkout itself (its models are the package ``models``)."""
        return self.models == INSTALL / "models"


def load_project(root: Path) -> Project:
    """The project at ``root``: its ``roughgen.toml`` read strictly, or the defaults when it has none."""
    root = root.resolve()
    path = root / PROJECT_FILE
    table: dict = {}
    if path.is_file():
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ProjectError(f"{path}: {exc}") from None
        unknown = sorted(set(data) - {"project"})
        if unknown or not isinstance(data.get("project", {}), dict):
            raise ProjectError(f"{path}: only a [project] table is read, found {', '.join(unknown) or 'project'}")
        table = data.get("project", {})
        bad = sorted(set(table) - set(_KEYS))
        if bad:
            raise ProjectError(f"{path}: unknown key [project] {bad[0]} (known: {', '.join(_KEYS)})")
        for key, value in table.items():
            if not isinstance(value, str) or not value:
                raise ProjectError(f"{path}: [project] {key} must be a non-empty string, got {value!r}")

    def folder(key: str) -> Path:
        p = (root / table.get(key, key)).resolve()
        if not p.is_relative_to(root):
            raise ProjectError(f"{path}: [project] {key} = {table.get(key, key)!r} leaves the project folder")
        return p

    folders = {key: folder(key) for key in ("models", "generated", "build", "out")}
    for a, pa in folders.items():
        for b, pb in folders.items():
            if a < b and (pa.is_relative_to(pb) or pb.is_relative_to(pa)):
                raise ProjectError(
                    f"{path}: [project] {a} and {b} are one folder or one holds the other ({pa}, {pb}); "
                    "give each its own folder"
                )
    return Project(root, table.get("name", root.name), **folders)


def find_root(start: Path) -> Path | None:
    """The nearest folder at or above ``start`` holding ``roughgen.toml``."""
    for d in (start.resolve(), *start.resolve().parents):
        if (d / PROJECT_FILE).is_file():
            return d
    return None


def current() -> Project:
    """The project in use (see the module's docstring)."""
    env = os.environ.get("ROUGHGEN_ROOT")
    if env:
        if not Path(env).is_dir():
            raise ProjectError(f"ROUGHGEN_ROOT={env}: no such folder (unset it, or point it at a project)")
        return load_project(Path(env))
    return load_project(find_root(Path.cwd()) or INSTALL)


def outside_any_project() -> bool:
    """True when neither ``$ROUGHGEN_ROOT`` nor a ``roughgen.toml`` at or above the current folder names a
    project: the commands then work on roughgen's own checkout."""
    return not os.environ.get("ROUGHGEN_ROOT") and find_root(Path.cwd()) is None
