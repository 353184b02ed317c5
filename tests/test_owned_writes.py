"""Every write of the simulations, the sweeps, the bench and the report goes through base/owned.py:
a run folder is filled aside and swapped in only if it is new or an earlier run's (marked and unedited);
a failure or a kill leaves what was there; single files are replaced whole."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from base.owned import MARKER, OwnershipError, filled, staged_file, write_file
from sim.campaign import atomic_dir
from tests.test_faults import tree


def test_a_run_folder_is_marked_and_replaced_only_when_it_is_a_runs(tmp_path):
    run = tmp_path / "out" / "sixtrack-trench" / "unified"
    with atomic_dir(run) as tmp:
        (tmp / "metrics.json").write_text("{}\n")
    assert (run / MARKER).is_file() and (run / "metrics.json").read_text() == "{}\n"
    with atomic_dir(run) as tmp:  # an earlier run's: replaced
        (tmp / "metrics.json").write_text('{"again": 1}\n')
    assert "again" in (run / "metrics.json").read_text()
    (run / "notes.txt").write_text("the user's own\n")  # now it holds a file no run wrote
    before = tree(tmp_path)
    with pytest.raises(OwnershipError, match=r"notes\.txt"), atomic_dir(run) as tmp:
        (tmp / "metrics.json").write_text("{}\n")
    assert tree(tmp_path) == before


def test_a_failed_run_leaves_the_earlier_one_and_nothing_hidden(tmp_path):
    run = tmp_path / "unified"
    with filled(run, "sim") as tmp:
        (tmp / "metrics.json").write_text("{}\n")
    before = tree(tmp_path)
    with pytest.raises(RuntimeError, match="the simulator fell over"), filled(run, "sim") as tmp:
        (tmp / "metrics.json").write_text("half\n")
        raise RuntimeError("the simulator fell over")
    assert tree(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ["unified"]


def test_a_user_folder_is_never_replaced(tmp_path):
    mine = tmp_path / "unified"
    mine.mkdir()
    (mine / "thesis.tex").write_text("mine\n")
    before = tree(tmp_path)
    with pytest.raises(OwnershipError, match=r"thesis\.tex"), filled(mine, "sim"):
        pass
    assert tree(tmp_path) == before


KILLED = """
import os, sys, time
from pathlib import Path
from base.owned import filled
with filled(Path(sys.argv[1]), "sim") as tmp:
    (tmp / "metrics.json").write_text("half\\n")
    print("filling", flush=True)
    time.sleep(60)
"""


def test_a_killed_fill_is_cleared_by_the_next_one_beside_it(tmp_path):
    run = tmp_path / "unified"
    with filled(run, "sim") as tmp:
        (tmp / "metrics.json").write_text("{}\n")
    before = tree(run)
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(KILLED), str(run)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "filling"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert tree(run) == before  # the earlier run is as it was
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # the half-filled folder is left
    with filled(tmp_path / "decoupled", "sim") as tmp:  # the next fill in that folder clears it
        (tmp / "metrics.json").write_text("{}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["decoupled", "unified"]


def test_a_file_is_replaced_whole_or_not_at_all(tmp_path):
    path = tmp_path / "report.md"
    write_file(path, "first\n")
    with pytest.raises(ValueError, match="no table"), staged_file(path) as tmp:
        tmp.write_text("half of the")
        raise ValueError("no table")
    assert path.read_text() == "first\n" and [p.name for p in tmp_path.iterdir()] == ["report.md"]
    assert write_file(path, b"second\n").read_bytes() == b"second\n"


def test_no_layer_above_writes_around_base_owned():
    """sim/, bench/ and roughgen/ write files whole through base/owned.py: no ``.tmp`` of their own
    renamed into place, no run folder removed with rmtree."""
    root = Path(__file__).resolve().parents[1]
    found = []
    for part in ("sim", "bench", "roughgen"):
        for py in sorted((root / part).rglob("*.py")):
            for k, line in enumerate(py.read_text().splitlines(), 1):
                if (".tmp" in line and ("with_name" in line or "replace(" in line)) or "rmtree(" in line:
                    found.append(f"{py.relative_to(root)}:{k}: {line.strip()}")
    assert found == []
