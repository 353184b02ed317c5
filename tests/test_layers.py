"""The house's one direction (models -> codegen -> runtime -> sim -> bench -> roughgen) and no import
cycles, as ``make lint`` checks them: kept on the tree, broken by a deliberate back-import or cycle."""

from __future__ import annotations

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
