"""Model discovery: the models of the project in use, by name (see :mod:`models`)."""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
import traceback
from pathlib import Path

from base.errors import UnknownNameError
from base.project import Project, current
from models.common.declare import ModelError, check, returned
from models.common.spec import ModelDef
from models.common.urdf_model import URDF_FILE, load

#: The package name a user project's models folder is imported as.
PROJECT_PACKAGE = "roughgen_project_models"
_LOAD = re.compile(r"^def load\(", re.M)


def discover(folder: Path) -> dict[str, str]:
    """Model name -> kind (``"python"`` or ``"urdf"``) of every model in ``folder``, sorted by name."""
    found: dict[str, str] = {}
    if not folder.is_dir():
        return found
    for d in sorted(folder.iterdir()):
        if d.name.startswith((".", "_")) or not d.is_dir():
            continue
        init = d / "__init__.py"
        if init.is_file():
            if _LOAD.search(init.read_text(errors="replace")):
                found[d.name] = "python"
        elif (d / URDF_FILE).is_file():
            found[d.name] = "urdf"
    return found


def model_names(project: Project | None = None) -> list[str]:
    """The models of ``project`` (default: the project in use), sorted."""
    return sorted(discover((project or current()).models))


def models_dir() -> Path:
    return current().models


def _package(project: Project) -> str:
    """The package the project's models folder imports as (registered on first use)."""
    if project.is_install:
        return "models"
    pkg = sys.modules.get(PROJECT_PACKAGE)
    if pkg is None or list(getattr(pkg, "__path__", [])) != [str(project.models)]:
        spec = importlib.util.spec_from_loader(PROJECT_PACKAGE, loader=None, is_package=True)
        assert spec is not None
        spec.submodule_search_locations = [str(project.models)]
        pkg = importlib.util.module_from_spec(spec)
        for name in [m for m in sys.modules if m == PROJECT_PACKAGE or m.startswith(PROJECT_PACKAGE + ".")]:
            del sys.modules[name]  # another project's models, imported before
        sys.modules[PROJECT_PACKAGE] = pkg
    return PROJECT_PACKAGE


def load_model(name: str) -> ModelDef:
    """Build the named model's CasADi functions from its data files."""
    project = current()
    kinds = discover(project.models)
    if name not in kinds:
        known = ", ".join(sorted(kinds)) or "none"
        raise UnknownNameError(f"unknown model '{name}' in {project.models} (known: {known})")
    if kinds[name] == "urdf":
        return check(load(project.models / name))
    try:
        module = importlib.import_module(f"{_package(project)}.{name}")
        made = module.load()
    except Exception as exc:  # the user's code: one line naming where it failed, not a traceback
        where = _where(exc, project.models / name)
        raise ModelError(f"models/{name}: load() failed{where}: {type(exc).__name__}: {exc}") from None
    model = returned(name, made)
    if model.name != name:
        raise ModelError(f"models/{name}: load() returned a model named '{model.name}'; name it after its folder")
    return check(model)


def _where(exc: BaseException, folder: Path) -> str:
    """`` at <file>:<line>`` of the innermost frame in the model's folder, if any."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename).is_relative_to(folder)]
    if not frames:
        return ""
    f = frames[-1]
    return f" at {Path(f.filename).relative_to(folder.parent)}:{f.lineno}"
