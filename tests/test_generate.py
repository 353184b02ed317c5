"""Generation is deterministic, atomic, incremental and reviewable; ``--check`` catches a stale tree."""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from codegen.generate import is_stale
from tests.conftest import copy_sources, record


def snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A copy of the project's sources and generated tree, to edit freely."""
    return copy_sources(tmp_path)


def roughgen(root: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROUGHGEN_ROOT=str(root), PYTHONPATH=str(root))
    return subprocess.run(
        [sys.executable, "-c", "import sys; from roughgen.cli import main; sys.exit(main())", *args],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
    )


def test_committed_tree_is_up_to_date():
    assert is_stale("sixtrack") is None


def test_regeneration_is_byte_identical(project):
    first = snapshot(project / "generated")
    r = roughgen(project, "generate", "--force")
    assert r.returncode == 0, r.stderr
    assert snapshot(project / "generated") == first


def test_noop_generate_rewrites_nothing_and_is_fast(project):
    gen = project / "generated" / "sixtrack"
    mtimes = {p: p.stat().st_mtime_ns for p in gen.iterdir()}
    t0 = time.perf_counter()
    r = roughgen(project, "generate")
    elapsed = time.perf_counter() - t0
    assert r.returncode == 0 and "sixtrack: up to date" in r.stdout
    assert {p: p.stat().st_mtime_ns for p in gen.iterdir()} == mtimes
    record("noop_generate", {"seconds": elapsed})


def test_check_fails_on_stale_tree_and_edit_is_reported(project):
    params = project / "models" / "sixtrack" / "params.toml"
    text = params.read_text()
    edited = re.sub(r"^K = [0-9.]+", "K = 0.77", text, count=1, flags=re.MULTILINE)
    assert edited != text
    params.write_text(edited)
    r = roughgen(project, "generate", "--check")
    assert r.returncode == 1 and "stale" in r.stdout
    r = roughgen(project, "generate")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert any(line.split()[:2] == ["changed", "ctrl"] for line in lines), r.stdout
    assert any(line.split()[:2] == ["unchanged", "end_points_body"] for line in lines), r.stdout
    assert roughgen(project, "generate", "--check").returncode == 0


def test_hand_edit_of_generated_file_is_stale(project):
    f = project / "generated" / "sixtrack" / "sixtrack_slip_ratios.c"
    f.write_text(f.read_text() + "\n")
    r = roughgen(project, "generate", "--check")
    assert r.returncode == 1 and "edited" in r.stdout


def test_failure_part_way_leaves_generated_untouched(project):
    before = snapshot(project / "generated")
    params = project / "models" / "sixtrack" / "params.toml"
    params.write_text(params.read_text().replace("K = 0.4 ", "K = 0.6 "))
    # Inject: the emitter fails on the fourth function, after three were rendered.
    emit = project / "codegen" / "views.py"
    emit.write_text(
        emit.read_text().replace(
            '        kernel = make_kernel(rm, f"{c_name}_", real, macro)\n',
            "        if k == 4:\n            raise RuntimeError('injected failure')\n"
            '        kernel = make_kernel(rm, f"{c_name}_", real, macro)\n',
        )
    )
    r = roughgen(project, "generate")
    assert r.returncode != 0 and "injected failure" in r.stderr
    assert len(r.stderr.strip().splitlines()[-1]) < 200  # one clear line at the end
    assert snapshot(project / "generated") == before
    assert not list((project / "generated").glob(".staging-*"))


def _c_and_h(folder: Path) -> dict[str, str]:
    return {k: v for k, v in snapshot(folder).items() if k.endswith((".c", ".h"))}


def test_reworded_docstrings_rewrite_no_c_or_h_file(project):
    """The generated files name no source hash (the manifest does): a change that leaves the C as it was
    passes ``generate --check`` (built in memory, compared file by file) and ``generate`` rewrites at most
    the manifests; a parameter's edit still fails the check."""
    before = _c_and_h(project / "generated")
    for rel in ("codegen/emit.py", "models/common/spatial.py", "base/contract.py"):
        path = project / rel
        path.write_text(path.read_text().replace('"""', '"""Reworded. ', 1))
    r = roughgen(project, "generate", "--check")
    assert r.returncode == 0 and r.stdout.count("its sources changed, its C did not") == 3, r.stdout
    r = roughgen(project, "generate")
    assert r.returncode == 0, r.stderr
    assert _c_and_h(project / "generated") == before
    assert roughgen(project, "generate", "--check").stdout.count(": up to date\n") == 3
    params = project / "models" / "rover" / "params.toml"
    params.write_text(
        re.sub(r"^(mass_suspended_kg = )([0-9.]+)", r"\g<1>301.0", params.read_text(), count=1, flags=re.M)
    )
    r = roughgen(project, "generate", "--check", "rover")
    assert r.returncode == 1 and "rover: stale" in r.stdout, r.stdout


def test_a_new_module_of_the_generator_is_part_of_the_hash(project):
    """No hand-kept list: a module the generator starts importing is hashed, so a change to it that
    changes the C fails ``generate --check``."""
    (project / "codegen" / "extra.py").write_text('NOTE = "first"\n')
    emit = project / "codegen" / "emit.py"
    text = emit.read_text().replace("import heapq\n", "import heapq\n\nfrom codegen.extra import NOTE\n", 1)
    emit.write_text(text.replace("return Kernel(code=code,", 'return Kernel(code=f"/* {NOTE} */\\n" + code,', 1))
    # one model is enough to show it (the change reaches every model's C alike)
    assert roughgen(project, "generate", "rover").returncode == 0
    assert roughgen(project, "generate", "--check", "rover").returncode == 0
    (project / "codegen" / "extra.py").write_text('NOTE = "second"\n')
    r = roughgen(project, "generate", "--check", "rover")
    assert r.returncode == 1 and "rover: stale" in r.stdout, r.stdout
    assert roughgen(project, "generate", "rover").returncode == 0
    assert "/* second */" in (project / "generated" / "rover" / "rover_llt.c").read_text()
