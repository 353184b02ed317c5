"""The robots of ``tests/test_rbd_bases.py`` (Panda and UR5 on fixed bases, Talos with mimic grippers,
Go1, iCub) imported into a user's project with ``roughgen generate --urdf``, their dynamics generated
(mass matrix, bias forces, RNEA, ABA, RNEA derivatives), compiled, and the C equal to CasADi."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from roughgen.checks import TOLERANCE
from tests.conftest import ROOT, record, roughgen_in
from tests.test_rbd_bases import ROBOTS, erd

pytest.importorskip("pinocchio")  # example-robot-data comes with it

DYNAMICS = ["mass_matrix", "bias_forces", "inverse_dynamics", "forward_dynamics", "rnea_derivatives"]
N = 50


def _roughgen(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    r = roughgen_in(cwd, *args, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def _c_vs_casadi(project: Path, robot: str) -> dict[str, float]:
    """``roughgen.checks.c_vs_casadi`` run inside the project (its models, its generated C)."""
    env = {k: v for k, v in os.environ.items() if k != "ROUGHGEN_ROOT"} | {"PYTHONPATH": str(ROOT)}
    code = f"import json; from roughgen.checks import c_vs_casadi; print(json.dumps(c_vs_casadi({robot!r}, n={N})))"
    r = subprocess.run([sys.executable, "-c", code], cwd=project, env=env, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    home = tmp_path_factory.mktemp("bases")
    _roughgen(home, "init", "robots")
    proj = home / "robots"
    for robot, (relative, base, given) in ROBOTS.items():
        r = _roughgen(
            proj, "generate", "--urdf", str(erd(relative)), "--name", robot, *(["--base", base] if given else [])
        )
        assert f"{robot}: {base} base (" in r.stderr, r.stderr
        settings = proj / "models" / robot / "frames.toml"
        settings.write_text(settings.read_text() + f"functions = {json.dumps(DYNAMICS)}\n")
    _roughgen(proj, "generate")
    return proj


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_generated_c_equals_casadi(project, robot):
    errs = _c_vs_casadi(project, robot)
    assert sorted(errs) == sorted(DYNAMICS)
    record(f"c_vs_casadi_urdf_{robot}", {"inputs_per_function": N, "max_rel_err": errs})
    assert max(errs.values()) <= TOLERANCE["double"], errs
