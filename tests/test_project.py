"""A project of the user's own, outside the checkout: ``roughgen init``, a second model copied from the
example, a URDF robot, and every command run from inside it, with no file of the checkout changed."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pybullet_data
import pytest

from base.project import ProjectError, load_project
from tests.conftest import CROSS, QEMU, ROOT

A1 = Path(pybullet_data.getDataPath()) / "a1" / "a1.urdf"
KUKA = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
ROUGHGEN = [sys.executable, "-c", "import sys; from roughgen.cli import main; sys.exit(main())"]


def checkout_state() -> str:
    """What a user project must never change: the checkout's tracked and untracked files but its caches
    and outputs, hashed."""
    listed = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    h = hashlib.sha256()
    for rel in sorted(listed):
        p = ROOT / rel
        if p.is_file():
            h.update(rel.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def run(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """``roughgen ARGS`` as a user types it in ``cwd``: the project found from the folder, not the env."""
    env = {k: v for k, v in os.environ.items() if k != "ROUGHGEN_ROOT"}
    env["PYTHONPATH"] = str(ROOT)
    r = subprocess.run([*ROUGHGEN, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"roughgen {' '.join(args)}: {r.stderr[-2000:]}"
    return r


@pytest.fixture(scope="module")
def user(tmp_path_factory) -> Path:
    """A new project with the example model, a copy of it under another name, a1 and the kuka iiwa arm
    from their URDFs."""
    before = checkout_state()
    home = tmp_path_factory.mktemp("home")
    run(home, "init", "robots")
    proj = home / "robots"
    shutil.copytree(proj / "models" / "pendulum", proj / "models" / "arm")
    (proj / "models" / "arm" / "params.toml").write_text(
        (proj / "models" / "arm" / "params.toml").read_text().replace("mass_kg = 1.2", "mass_kg = 2.5")
    )
    run(proj, "generate", "--urdf", str(A1), "--name", "dog", "--frames", "FR_toe,FL_toe")
    arm = run(proj, "generate", "--urdf", str(KUKA), "--name", "myarm")
    assert "myarm: fixed base (the root link 'lbr_iiwa_link_0' and the links fixed to it have no mass)" in arm.stderr
    run(proj / "models", "generate")  # from a folder inside the project
    yield proj
    assert checkout_state() == before, "a command in the user's project changed the roughgen checkout"


def test_models_are_discovered_and_generated_in_the_project(user):
    listed = json.loads(run(user, "list", "--json").stdout)
    assert sorted(listed) == ["arm", "dog", "myarm", "pendulum"]
    assert all(listed[m]["generated"] for m in listed)
    assert "2.5 kg" in listed["arm"]["doc"] and "1.2 kg" in listed["pendulum"]["doc"]
    assert listed["dog"]["coordinates"]["q"][7] == "FR_hip_joint"
    assert listed["dog"]["doc"].startswith("floating-base dynamics")
    arm = listed["myarm"]
    assert arm["doc"].startswith("fixed-base dynamics of the URDF robot 'lbr_iiwa' (7 joints")
    assert arm["coordinates"]["q"] == arm["coordinates"]["v"] == [f"lbr_iiwa_joint_{k}" for k in range(1, 8)]
    assert arm["functions"]["mass_matrix"]["outputs"][0]["shape"] == [7, 7]
    assert "fixed-base dynamics" in (user / "generated" / "myarm" / "myarm.h").read_text()
    for m in listed:
        assert (user / "generated" / m / "manifest.json").is_file()
    assert run(user, "generate", "--check").returncode == 0


def test_builds_and_eval_in_the_project(user):
    run(user, "build", "--target", "host")
    assert (user / "build" / "host" / "double" / "libarm.so").is_file()
    assert (user / "build" / "host" / "double" / "libmyarm.so").is_file()
    if CROSS:
        run(user, "build", "--target", "cortex-m4", "--precision", "single")
        assert (user / "build" / "cortex-m4" / "single" / "libarm.a").is_file()
        assert (user / "build" / "cortex-m4" / "single" / "libmyarm.a").is_file()
    inputs = json.dumps({"q": 0.3, "dq": -1.0, "q_ref": 0.8, "integral": 0.01})
    c = json.loads(run(user, "eval", "arm", "ctrl", "--inputs", inputs, "--backend", "c").stdout)
    ca = json.loads(run(user, "eval", "arm", "ctrl", "--inputs", inputs).stdout)
    assert c.keys() == ca.keys() and all(abs(c[k] - ca[k]) <= 1e-12 * max(1.0, abs(ca[k])) for k in c)


@pytest.mark.skipif(not (CROSS and QEMU), reason="arm-none-eabi-gcc or qemu-system-arm not installed")
def test_deploy_and_run_target_in_the_project(user):
    run(user, "deploy", "arm", "--out", "firmware/arm")
    assert (user / "firmware" / "arm" / "Makefile").is_file()
    report = json.loads(run(user, "run-target", "pendulum", "--vectors", "8").stdout)
    assert report["status_mismatches"] == 0 and report["max_rel_err"] < 1e-4
    assert (user / "out" / "deploy" / "pendulum" / "report.json").is_file()
    # a URDF model is a model like the others: its tick is one call of its bias forces on sampled states
    run(user, "deploy", "myarm", "--out", "firmware/myarm")
    assert (user / "firmware" / "myarm" / "Makefile").is_file()
    report = json.loads(run(user, "run-target", "myarm", "--vectors", "8").stdout)
    assert report["status_mismatches"] == 0 and report["max_rel_err"] < 1e-4, report
    assert report["statuses_target"]["ok"] == 7 and report["statuses_target"]["bad_input"] == 1  # tick 3: NaN


def test_bench_in_the_project(user):
    run(user, "bench", "--quick")
    bench = json.loads((user / "out" / "bench.json").read_text())
    assert {"arm.ctrl", "pendulum.ctrl", "dog.mass_matrix"} <= set(bench)
    assert bench["arm.ctrl"]["c_ns_median"] > 0
    # the static figures beside the timings: the dog's mass matrix is floating-point arithmetic and
    # trigonometry of its joint angles
    mm = bench["dog.mass_matrix"]
    assert mm["fp_instructions"] > 100 and mm["libm_calls"], mm


def test_the_projects_own_tests_pass(user):
    env = {k: v for k, v in os.environ.items() if k != "ROUGHGEN_ROOT"}
    env["PYTHONPATH"] = str(ROOT)
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist"],
        cwd=user,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout[-3000:]
    assert " passed" in r.stdout and " failed" not in r.stdout


def test_init_refuses_a_folder_that_is_not_new_or_empty(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("\\documentclass{article}\n")
    env = {k: v for k, v in os.environ.items() if k != "ROUGHGEN_ROOT"}
    env["PYTHONPATH"] = str(ROOT)
    for target in (str(tmp_path / "mine"), str(ROOT / "inside")):
        r = subprocess.run([*ROUGHGEN, "init", target], cwd=tmp_path, env=env, capture_output=True, text=True)
        assert r.returncode == 2 and "refusing" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "\\documentclass{article}\n"
    assert not (ROOT / "inside").exists()


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[project]\nmodel = 'x'\n", "unknown key [project] model"),
        ("[project]\nmodels = '../elsewhere'\n", "leaves the project folder"),
        ("[projects]\n", "only a [project] table"),
        ("[project]\nout = 3\n", "non-empty string"),
    ],
)
def test_a_bad_project_file_names_the_key(tmp_path, text, words):
    (tmp_path / "roughgen.toml").write_text(text)
    with pytest.raises(ProjectError, match=words.replace("[", r"\[").replace("]", r"\]")):
        load_project(tmp_path)


def test_a_default_folder_linked_out_of_the_project_is_refused_by_name(tmp_path):
    """``build`` not set in the file, but a link to a folder elsewhere: a clear refusal, not a crash."""
    (tmp_path / "proj").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "proj" / "build").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ProjectError, match=r"\[project\] build = 'build' leaves the project folder"):
        load_project(tmp_path / "proj")


@pytest.mark.parametrize("where", ["before", "after"])
def test_a_moved_project_is_up_to_date_wherever_it_sorts(user, where):
    """The fingerprints name files relative to the project and to roughgen: a copy of the project in a
    folder that sorts before the checkout, or after it, is as up to date as the original."""
    name = f"0{ROOT.name}-copy-{os.getpid()}" if where == "before" else f"{ROOT.name}~copy-{os.getpid()}"
    copy = ROOT.with_name(name)
    assert (copy.parts < ROOT.parts) == (where == "before")
    try:
        shutil.copytree(user, copy, ignore=shutil.ignore_patterns("build", "out", "__pycache__"))
        assert "up to date" in run(copy, "generate", "--check").stdout
    finally:
        shutil.rmtree(copy, ignore_errors=True)
