"""``roughgen init DIR``: a project of the user's own, outside the roughgen checkout.

It holds ``roughgen.toml``, one example CasADi model with a controller and its parameters
(``models/pendulum/``), and tests that run roughgen's checks on every model of the project. The
folder is written staged and swapped in (:mod:`base.owned`): it must be new or empty.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from base.owned import OwnershipError, replaced
from base.project import INSTALL, PROJECT_FILE
from codegen.urdf_import import toml_string

STARTER = Path(__file__).resolve().parent / "starter"


def project_file(name: str) -> str:
    return (
        "# A roughgen project: `roughgen` run anywhere in this folder works on its models.\n"
        f"[project]\nname = {toml_string(name)}\n"
        'models = "models"        # model packages (load() -> ModelDef) and URDF folders (model.urdf)\n'
        'generated = "generated"  # the generated C, one folder per model (commit it)\n'
        'build = "build"          # compiled libraries\n'
        'out = "out"              # reports, deploy folders\n'
    )


def init(target: Path, name: str | None = None) -> Path:
    """Write the starter project at ``target`` (new or empty); returns its folder."""
    real = target.resolve()
    if real.is_relative_to(INSTALL):
        raise OwnershipError(
            f"refusing to make a project inside the roughgen checkout ({INSTALL}): choose a folder outside it"
        )
    with replaced(target, "init", how="choose a new or empty folder") as tmp:
        shutil.copytree(STARTER, tmp, dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__", "gitignore"))
        shutil.copy(STARTER / "gitignore", tmp / ".gitignore")
        (tmp / PROJECT_FILE).write_text(project_file(name or real.name))
    return target
