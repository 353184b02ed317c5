"""The house's one direction (base -> models -> codegen -> runtime -> sim -> bench -> roughgen) and no
import cycles, as ``make lint`` checks them: kept on the tree, broken by a deliberate back-import or
cycle; and no module under models/ reaches a path outside models/."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

PACKAGES = ("base", "models", "codegen", "runtime", "sim", "bench", "roughgen")
LINT = Path(sys.executable).with_name("lint-imports")


def lint(root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run(
        [str(LINT), "--no-cache", "--config", str(root / "pyproject.toml")],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    for d in PACKAGES:
        shutil.copytree(ROOT / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__", "*.json", "*.npz"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    return tmp_path


pytestmark = pytest.mark.skipif(not LINT.exists(), reason="import-linter not installed (make env)")


def test_the_tree_keeps_both_contracts(tree):
    r = lint(tree)
    assert r.returncode == 0, r.stdout[-2000:]
    assert "2 kept, 0 broken" in r.stdout


@pytest.mark.parametrize(
    ("file", "line", "broken"),
    [
        ("models/common/linalg.py", "import sim.world  # a model reaching up into the simulator", "one direction"),
        ("base/owned.py", "import models.common.spec  # the bottom layer reaching up into the models", "one direction"),
        ("codegen/build.py", "import runtime.loader  # the generator reaching up into the runtime", "one direction"),
        ("sim/sixtrack/tuned.py", "import sim.sixtrack.tune  # tune imports tuned: a cycle", "no import cycles"),
    ],
)
def test_a_back_import_or_a_cycle_breaks_the_lint(tree, file, line, broken):
    path = tree / file
    path.write_text(path.read_text() + "\n" + line + "\n")
    r = lint(tree)
    assert r.returncode != 0, r.stdout[-2000:]
    assert f"{broken}" in r.stdout and "BROKEN" in r.stdout


#: Folder names of the layers above the models and of a project's outputs: a path built from one of
#: them inside models/ is a model reading what is not its own.
OUTSIDE = {"base", "codegen", "runtime", "sim", "bench", "roughgen", "generated", "build", "out", "tests"}


def escapes(source: str) -> list[str]:
    """Expressions of a module that climb out of its package folder (``parents[k]``, ``.parent.parent``)
    or name a folder outside models/ in a path (``... / "runtime"``, ``Path("codegen/...")``)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr == "parents":
            found.append(f"line {node.lineno}: .parents")
        parent = isinstance(node, ast.Attribute) and node.attr == "parent"
        if parent and isinstance(node.value, ast.Attribute) and node.value.attr == "parent":
            found.append(f"line {node.lineno}: .parent.parent")
        strings = []
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            strings = [
                n.value for n in (node.left, node.right) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            ]
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Path":
            strings = [a.value for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]
        for text in strings:
            first = Path(text).parts[0] if Path(text).parts else ""
            if first in OUTSIDE or text.startswith(".."):
                found.append(f"line {node.lineno}: {text!r}")
    return found


def test_no_model_reads_a_path_outside_models():
    found = {}
    for py in sorted((ROOT / "models").rglob("*.py")):
        if hits := escapes(py.read_text()):
            found[str(py.relative_to(ROOT))] = hits
    assert found == {}


def test_the_path_check_sees_a_model_reaching_out():
    assert escapes('from pathlib import Path\nC = Path(__file__).resolve().parents[1] / "runtime" / "c"\n')
    assert escapes("HERE = Path(__file__).parent.parent\n")
    assert escapes('P = Path("codegen/templates")\n')
    assert not escapes('HERE = Path(__file__).resolve().parent\nP = HERE / "params.toml"\n')
