"""The contracts between Python and C are declared once (base/contract.py and a model's headers): no
status code, limit or port value is written in a second source file, and a changed declaration changes
the generated C, the manifest and the ctypes view together."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from base import contract
from base.contract import MODEL_STATUSES, QP_STATUSES, RG_QP
from tests.conftest import ROOT, copy_sources
from tests.test_generate import roughgen

#: The product's own sources: what a declaration's value could be copied into (tests assert values).
SCANNED = ("base", "models", "codegen", "runtime", "sim", "bench", "roughgen")
SUFFIXES = (".py", ".c", ".h", ".jinja", ".cpp")


def sources() -> dict[Path, list[str]]:
    out = {}
    for part in SCANNED:
        for p in sorted((ROOT / part).rglob("*")):
            if p.suffix in SUFFIXES and "__pycache__" not in p.parts and p.is_file():
                out[p] = p.read_text(errors="replace").splitlines()
    return out


def declared() -> list[tuple[str, str, str]]:
    """(C name, short name, value) of every status and limit declared in base/contract.py, and of the
    biped tick's own status. OK is 0 everywhere in C: its copies are not told from a local ``ok = 0``."""
    rows = [(f"ROVER_{s.name}", s.name, str(s.value)) for s in MODEL_STATUSES if s.value]  # any model's prefix
    rows += [(f"RG_QP_{s.name}", s.name, str(s.value)) for s in QP_STATUSES if s.value]
    rows += [(c.name, c.name.removeprefix("RG_QP_"), str(c.value)) for c in RG_QP.header.consts if not c.real]
    rows += [(c.name, c.name.removeprefix("RG_"), str(c.value)) for c in contract.LOOP_HEADER.consts]
    rows.append(("BIPED_WBC_FALLBACK", "FALLBACK", str(contract.FIRST_OWN_STATUS)))
    return rows


def copies(files: dict[Path, list[str]], name: str, short: str, value: str) -> list[str]:
    """Lines outside base/contract.py that give ``name`` (or its short name) the value ``value``: a
    ``#define``, an assignment, a mapping entry or a status table's ``value: "label"``."""
    label = short.lower().replace("_", " ")
    names = rf"(?:{re.escape(name)}|{re.escape(short)})"
    patterns = [
        re.compile(rf"#define\s+\w*{names}\s+\(*{re.escape(value)}\b"),
        re.compile(rf"\b{names}\s*(?::\s*int\s*)?=\s*{re.escape(value)}\b", re.I),
        re.compile(rf"[\"']{names}[\"']\s*:\s*{re.escape(value)}\b", re.I),
        re.compile(rf"\b{re.escape(value)}\s*:\s*[\"']{re.escape(label)}[\"']", re.I),
    ]
    hits = []
    for path, lines in files.items():
        if path == ROOT / "base" / "contract.py":
            continue
        for k, line in enumerate(lines, 1):
            if any(p.search(line) for p in patterns):
                hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    return hits


def test_no_declared_value_is_written_twice():
    files = sources()
    found = {name: copies(files, name, short, value) for name, short, value in declared()}
    assert {k: v for k, v in found.items() if v} == {}
    # the solver's "no bound": its value appears nowhere but in its declaration
    inf = re.compile(r"(?<![\w.])1(?:\.0*)?e\+?20\b")
    written = [
        f"{p.relative_to(ROOT)}:{k}" for p, lines in files.items() for k, ln in enumerate(lines, 1) if inf.search(ln)
    ]
    assert written == ["base/contract.py:" + str(_line_of("QP_INF = "))]


def _line_of(text: str) -> int:
    lines = (ROOT / "base" / "contract.py").read_text().splitlines()
    return next(k for k, ln in enumerate(lines, 1) if ln.startswith(text))


def test_the_check_finds_a_copy(tmp_path):
    """The scan above is not blind: each way of copying a value is found."""
    files = {
        ROOT / "runtime" / "a.py": ['STATUS = {0: "ok", 3: "not convex"}'],
        ROOT / "runtime" / "b.h": ["#define RG_QP_BAD_SIZE 4"],
        ROOT / "models" / "c.py": ["FALLBACK = 5"],
    }
    assert copies(files, "RG_QP_NOT_CONVEX", "NOT_CONVEX", "3") == [
        'runtime/a.py:1: STATUS = {0: "ok", 3: "not convex"}'
    ]
    assert copies(files, "RG_QP_BAD_SIZE", "BAD_SIZE", "4") == ["runtime/b.h:1: #define RG_QP_BAD_SIZE 4"]
    assert copies(files, "BIPED_WBC_FALLBACK", "FALLBACK", "5") == ["models/c.py:1: FALLBACK = 5"]


#: In the copy: a controller status and the solver's row limit declared anew.
EDITS = {'Status("BAD_OUTPUT", 2,': 'Status("BAD_OUTPUT", 7,', 'Const("RG_QP_MAX_M", 96,': 'Const("RG_QP_MAX_M", 80,'}

PROBE = """
import json, sys
import numpy as np
from pathlib import Path
from codegen.targets.host.build import build_host
from runtime.loader import Library
from runtime.qp import QPSolver, build_solver
from base import paths
lib = Library(build_host("rover"), paths.generated_dir() / "rover" / "manifest.json")
solver = QPSolver(build_solver(Path(sys.argv[1])))
n, m = 2, 90  # more rows than the new limit, fewer than the old
status, _, _ = solver.solve(np.eye(n), np.zeros(n), np.ones((m, n)), -np.ones(m), np.ones(m))
print(json.dumps({"bad_output": lib.status("bad output"), "max_m": solver.limits["RG_QP_MAX_M"],
                  "bad_size": solver.BAD_SIZE, "status": status}))
"""


def test_a_changed_declaration_changes_c_manifest_and_ctypes_together(tmp_path):
    project = copy_sources(tmp_path / "project")
    decl = project / "base" / "contract.py"
    text = decl.read_text()
    for old, new in EDITS.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    decl.write_text(text)
    assert roughgen(project, "generate", "--check", "rover").returncode == 1  # its C depends on the declaration
    for name in ("rover", "biped"):  # a status every model returns; the solver the biped ships
        r = roughgen(project, "generate", name)
        assert r.returncode == 0, r.stderr
    gen = project / "generated"
    assert "#define ROVER_BAD_OUTPUT 7 " in (gen / "rover" / "rover.h").read_text()
    assert "#define RG_QP_MAX_M 80 " in (gen / "biped" / "rg_qp_contract.h").read_text()
    rover = json.loads((gen / "rover" / "manifest.json").read_text())
    biped = json.loads((gen / "biped" / "manifest.json").read_text())
    assert rover["contract"]["statuses"]["bad output"] == 7
    assert biped["contract"]["headers"]["rg_qp_contract.h"]["consts"]["RG_QP_MAX_M"] == 80
    env = dict(os.environ, ROUGHGEN_ROOT=str(project), PYTHONPATH=str(project))
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(tmp_path / "qp")], cwd=project, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout)
    assert seen == {"bad_output": 7, "max_m": 80, "bad_size": 4, "status": 4}, seen
