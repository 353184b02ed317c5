"""Fault injection: bad folders, names, inputs and interruptions give one line, a non-zero exit, and leave
every file of the user's and ``generated/`` byte-for-byte as they were (trees hashed before and after)."""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pybullet_data
import pytest

from base import owned
from base.errors import BUG_EXIT
from roughgen.cli import parser
from tests.conftest import ROOT, copy_sources, roughgen_in
from tests.test_generate import roughgen

A1 = Path(pybullet_data.getDataPath()) / "a1" / "a1.urdf"


def tree(folder: Path) -> dict[str, str]:
    """Every file and symlink under ``folder`` (caches aside) with its hash: what a test compares."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if "__pycache__" in p.parts or p.is_dir():
            continue
        out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A copy of the project to break freely; the user's own folder ``notes/`` beside it."""
    root = tmp_path / "project"
    copy_sources(root)
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("the user's own notes\n")
    return root


def one_line_error(r: subprocess.CompletedProcess, code: int, *words: str) -> str:
    """The run failed with ``code`` and a single stderr line holding ``words``, and no traceback."""
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith(("rover:", "sixtrack:", "biped:"))]
    assert r.returncode == code, (r.returncode, r.stderr)
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ---- deploy: only into a new, empty or earlier deploy folder -------------------------------------------------


@pytest.mark.parametrize("where", ["notes", ".", "root", "/", "home", "parent"])
def test_deploy_refuses_folders_it_does_not_own(project, where):
    out = {
        "notes": str(project.parent / "notes"),
        ".": ".",
        "root": str(project),
        "/": "/",
        "home": str(Path.home()),
        "parent": str(project.parent),
    }[where]
    before = tree(project.parent)
    r = roughgen(project, "deploy", "rover", "--out", out)
    one_line_error(r, 2, "refusing to replace")
    r_force = roughgen(project, "deploy", "rover", "--out", out, "--force")
    one_line_error(r_force, 2, "refusing to replace")
    assert tree(project.parent) == before


def test_deploy_replaces_its_own_folder_and_only_edited_with_force(project):
    out = project.parent / "deployed"
    assert roughgen(project, "deploy", "rover", "--out", str(out)).returncode == 0
    assert (out / owned.MARKER).is_file() and (out / "Makefile").is_file()
    assert oct(out.stat().st_mode & 0o777) == oct(0o777 & ~_umask())  # not mkdtemp's 0700
    (out / "build" / "app").mkdir(parents=True)
    (out / "build" / "app" / "main.o").write_bytes(b"\0")  # the folder's own build output
    assert roughgen(project, "deploy", "rover", "--out", str(out)).returncode == 0
    (out / "Makefile").write_text((out / "Makefile").read_text() + "# my tweak\n")
    (out / "mine.c").write_text("int x;\n")
    before = tree(project.parent)
    r = roughgen(project, "deploy", "rover", "--out", str(out))
    one_line_error(r, 2, "mine.c", "Makefile", "--force")
    assert tree(project.parent) == before
    assert roughgen(project, "deploy", "rover", "--out", str(out), "--force").returncode == 0
    assert not (out / "mine.c").exists() and "my tweak" not in (out / "Makefile").read_text()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_deploy_of_an_unknown_model_names_it(project):
    r = roughgen(project, "deploy", "nosuch", "--out", str(project.parent / "x"))
    one_line_error(r, 2, "unknown model 'nosuch'")
    assert not (project.parent / "x").exists()


# ---- generate --urdf: names and a failed import ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("common", "reserved"),
        ("sixtrack", "roughgen did not write"),
        ("class", "reserved"),
        ("rg", "reserved"),
        ("Bad-Name", "lowercase"),
        ("x*/y", "lowercase"),
        ("1abc", "lowercase"),
    ],
)
def test_urdf_names_that_cannot_be_a_model_are_refused(project, name, why):
    before = tree(project)
    r = roughgen(project, "generate", "--urdf", str(A1), "--name", name)
    one_line_error(r, 2, why)
    assert tree(project) == before


def test_an_existing_urdf_model_is_kept_when_its_replacement_fails(project, tmp_path):
    assert roughgen(project, "generate", "--urdf", str(A1), "--name", "dog").returncode == 0
    before = tree(project)
    r = roughgen(project, "generate", "--urdf", str(A1), "--name", "dog")
    one_line_error(r, 2, "models/dog exists", "--force")
    bad = tmp_path / "bad.urdf"
    bad.write_text(A1.read_text().replace('type="revolute"', 'type="screw"', 1))
    r = roughgen(project, "generate", "--urdf", str(bad), "--name", "dog", "--force")
    one_line_error(r, 2, "screw")
    assert tree(project) == before
    # the model folder is put back too when the URDF parses but generating it fails
    views = project / "codegen" / "views.py"
    failing = "def model_views(*a, **k):\n    raise RuntimeError('injected')\n\n\ndef _unused("
    views.write_text(views.read_text().replace("def model_views(", failing))
    before = tree(project)
    r = roughgen(project, "generate", "--urdf", str(A1), "--name", "dog", "--force", "--frames", "FR_toe")
    assert r.returncode != 0 and "injected" in r.stderr
    assert tree(project) == before


def test_names_with_quotes_and_comment_ends_reach_no_code_unescaped(project, tmp_path):
    """A link named with ``"`` and a robot named with ``*/ #error``: frames.toml reads back, the C builds."""
    text = A1.read_text().replace('"FR_toe"', '"FR_to&quot;e*/"')  # XML: the quote as an entity
    text = text.replace('<robot name="', '<robot name="x */ #error boom /* ', 1)
    urdf = tmp_path / "odd.urdf"
    urdf.write_text(text)
    r = roughgen(project, "generate", "--urdf", str(urdf), "--name", "odd")
    assert r.returncode == 0, r.stderr
    frames = tomllib.loads((project / "models" / "odd" / "frames.toml").read_text())["frames"]
    assert 'FR_to"e*/' in frames
    header = (project / "generated" / "odd" / "odd.h").read_text()
    assert "#error" not in re.sub(r"/\*.*?\*/", "", header, flags=re.S)  # only inside comments
    r = roughgen(project, "build", "odd")
    assert r.returncode == 0, r.stderr
    assert roughgen(project, "generate", "--check").returncode == 0


# ---- generate: all-or-nothing, the user's files in generated/ ------------------------------------------------


def _edit_params(project: Path) -> None:
    """A change that makes two models stale: each regenerates."""
    for model in ("sixtrack", "rover"):
        p = project / "models" / model / "params.toml"
        p.write_text(p.read_text() + "# edited\n")


def test_a_file_of_the_users_in_generated_is_never_deleted(project):
    (project / "generated" / "rover" / "my_notes.txt").write_text("keep me\n")
    _edit_params(project)
    before = tree(project)
    r = roughgen(project, "generate")
    one_line_error(r, 2, "my_notes.txt", "--force")
    assert tree(project) == before


def test_a_hand_edit_is_refused_and_force_says_it_is_replaced(project):
    f = project / "generated" / "sixtrack" / "sixtrack_slip_ratios.c"
    f.write_text(f.read_text() + "/* mine */\n")
    before = tree(project)
    r = roughgen(project, "generate")
    one_line_error(r, 2, "sixtrack_slip_ratios.c", "edited")
    assert tree(project) == before
    r = roughgen(project, "generate", "--force", "sixtrack")
    assert r.returncode == 0 and "replaced   sixtrack_slip_ratios.c" in r.stdout, r.stdout
    assert "/* mine */" not in f.read_text()


#: A driver that runs ``roughgen generate`` with the k-th rename of the swap failing (or the process
#: killed there, like ``kill -9``: no clean-up runs).
DRIVER = """
import os, sys
from base import owned
from roughgen.cli import main
k, how = int(sys.argv[1]), sys.argv[2]
calls = [0]
real = owned._rename
def rename(src, dst):
    calls[0] += 1
    if calls[0] == k:
        if how == "kill":
            os._exit(137)
        raise PermissionError(13, "Permission denied", str(src))
    real(src, dst)
owned._rename = rename
sys.exit(main(["generate"]))
"""


def _generate_with(project: Path, k: int, how: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROUGHGEN_ROOT=str(project), PYTHONPATH=str(project))
    return subprocess.run(
        [sys.executable, "-c", DRIVER, str(k), how], cwd=project, env=env, capture_output=True, text=True
    )


def test_generate_is_all_or_nothing_at_every_point_of_the_swap(project):
    """Two stale models: their swap has four renames. A failure at each leaves generated/ as it was and
    says which path in one line; a kill at each is undone by the next run."""
    _edit_params(project)
    before = tree(project)
    for k in (1, 2, 3, 4):
        r = _generate_with(project, k, "fail")
        one_line_error(r, 2, "Permission denied", "nothing was changed")
        assert tree(project) == before, f"failure at rename {k}"
    for k in (1, 2, 3, 4):
        r = _generate_with(project, k, "kill")
        assert r.returncode == 137
        owned.recover(project / "generated")  # what the next run does first
        assert tree(project) == before, f"kill at rename {k}"
    r = roughgen(project, "generate")
    assert r.returncode == 0, r.stderr
    assert not [p for p in (project / "generated").iterdir() if p.name.startswith(".")]
    assert roughgen(project, "generate", "--check").returncode == 0


def test_a_killed_run_leaves_nothing_behind_after_the_next(project):
    _edit_params(project)
    r = _generate_with(project, 3, "kill")  # the first model is swapped in, the second not yet
    assert r.returncode == 137 and list((project / "generated").glob(".*"))
    r = roughgen(project, "generate")
    assert r.returncode == 0, r.stderr
    assert not list((project / "generated").glob(".*"))


# ---- eval: never stale, strict JSON ---------------------------------------------------------------------------


def test_eval_c_refuses_a_stale_library(project):
    _edit_params(project)
    before = tree(project)
    r = roughgen(project, "eval", "rover", "llt", "--inputs", "{}", "--backend", "c")
    one_line_error(r, 2, "generated/rover is stale", "roughgen generate rover")
    assert tree(project) == before


@pytest.mark.parametrize(
    ("inputs", "words"),
    [
        ('{"q": [0, null, 1]}', ["'q' at index [1]", "null"]),
        ('{"q": true}', ["'q'", "true"]),
        ('{"q": "1"}', ["'q'", '"1"']),
        ('{"q": [[1, 2], [3, NaN]]}', ["NaN"]),
        ('{"q": Infinity}', ["Infinity"]),
        ('{"q": []}', ["empty"]),
        ("[1, 2]", ["JSON object"]),
    ],
)
def test_eval_reads_finite_numbers_only(project, inputs, words):
    r = roughgen(project, "eval", "biped", "com", "--inputs", inputs)
    one_line_error(r, 2, *words)


def test_eval_writes_non_finite_outputs_as_null_and_fails(project):
    q = [0.0] * 3 + [0.0, 0.0, 0.0, 0.0] + [0.0] * 12  # a zero quaternion: the rotation is 0/0
    r = roughgen(project, "eval", "biped", "com", "--inputs", json.dumps({"q": q}))
    assert r.returncode == 3, r.stderr
    out = json.loads(r.stdout)  # strict JSON: no bare NaN
    assert out["com"] == [None, None, None] or None in out["com"]
    assert "non-finite" in r.stderr


# ---- the command line ------------------------------------------------------------------------------------------


def test_every_option_has_help_text():
    missing = []
    for name, sub in parser()._subparsers._group_actions[0].choices.items():  # type: ignore[union-attr]
        missing += [f"{name} {a.dest}" for a in sub._actions if a.dest != "help" and not a.help]
    assert missing == []


@pytest.mark.parametrize(
    "args",
    [
        ["run-target", "rover", "--vectors", "0"],
        ["run-target", "rover", "--vectors", "x"],
        ["sim", "all", "--jobs", "0"],
    ],
)
def test_numeric_options_are_checked_before_any_work(project, args):
    before = tree(project)
    r = roughgen(project, *args)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert re.search(r"not in 1\.\.\d+|not an integer", r.stderr), r.stderr
    assert tree(project) == before


def _inject_bug(project: Path) -> None:
    """A ``KeyError`` in roughgen's own code, where ``roughgen list`` reads each manifest."""
    gen = project / "codegen" / "generate.py"
    text = gen.read_text()
    head = "def read_manifest(name: str) -> dict | None:\n"
    assert head in text
    gen.write_text(text.replace(head, head + '    raise KeyError("injected")\n', 1))


def test_a_bug_says_it_is_one_and_where_its_traceback_is(project):
    _inject_bug(project)
    before = tree(project)
    r = roughgen(project, "list")
    line = one_line_error(r, BUG_EXIT, "bug", "KeyError", "injected", "--debug")
    where = Path(re.search(r"traceback in (\S+?);", line).group(1))
    text = where.read_text()
    assert "Traceback" in text and 'raise KeyError("injected")' in text and "read_manifest" in text
    where.unlink()
    assert tree(project) == before
    debug = roughgen(project, "--debug", "list")
    assert debug.returncode == BUG_EXIT and 'raise KeyError("injected")' in debug.stderr
    Path(re.search(r"traceback in (\S+?);", debug.stderr).group(1)).unlink()


def test_a_user_error_stays_one_line_exit_2(project):
    one_line_error(roughgen(project, "generate", "nosuchmodel"), 2, "unknown model 'nosuchmodel'", "known:")
    one_line_error(
        roughgen(project, "eval", "sixtrack", "nosuchfunction", "--inputs", "{}"), 2, "no function 'nosuchfunction'"
    )


def test_a_closed_pipe_ends_quietly(project):
    env = dict(os.environ, ROUGHGEN_ROOT=str(project), PYTHONPATH=str(project))
    code = "import sys; from roughgen.cli import main; sys.exit(main())"
    r = subprocess.run(
        f"{sys.executable} -c '{code}' list --json | head -c 10",
        shell=True,
        cwd=project,
        env=env,
        capture_output=True,
        text=True,
    )
    assert r.stdout.startswith("{") and r.stderr == "", r.stderr


#: ``roughgen generate`` held in the middle of its swap (one model swapped in, the second not yet), so
#: that a Ctrl-C lands there every time
HELD = """
import os, sys, time
from base import owned
from roughgen.cli import main
calls = [0]
real = owned._rename
def rename(src, dst):
    calls[0] += 1
    if calls[0] == int(os.environ.get("HOLD_AT", "3")):
        print("held mid-swap", file=sys.stderr, flush=True)
        time.sleep(120)
    real(src, dst)
owned._rename = rename
sys.exit(main(["generate"]))
"""


def test_ctrl_c_mid_swap_exits_130_with_one_line_and_changes_nothing(project):
    _edit_params(project)
    before = tree(project)
    env = dict(os.environ, ROUGHGEN_ROOT=str(project), PYTHONPATH=str(project))
    proc = subprocess.Popen([sys.executable, "-c", HELD], cwd=project, env=env, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    for line in proc.stderr:  # wait until the first model is swapped in and the second is not
        if "held mid-swap" in line:
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130
    assert "Traceback" not in rest and "interrupted" in rest and len(rest.strip().splitlines()) == 1, rest
    assert tree(project) == before  # the model already swapped in was put back


def test_a_singular_urdf_is_refused_unless_allowed(project):
    rod = Path(pybullet_data.getDataPath()) / "random_urdfs" / "000" / "000.urdf"  # a free rod: no spin about its axis
    before = tree(project)
    r = roughgen(project, "generate", "--urdf", str(rod), "--name", "rod")
    one_line_error(r, 2, "the mass matrix is singular", "--allow-massless")
    assert tree(project) == before
    r = roughgen(project, "generate", "--urdf", str(rod), "--name", "rod", "--allow-massless")
    assert r.returncode == 0, r.stderr
    assert "allow_massless = true" in (project / "models" / "rod" / "frames.toml").read_text()
    assert roughgen(project, "generate", "--check").returncode == 0


def test_a_static_urdf_is_a_fixed_base_and_an_unphysical_one_mends(project):
    cartpole = Path(pybullet_data.getDataPath()) / "cartpole.urdf"  # a root of mass 0: PyBullet's static base
    r = roughgen(project, "generate", "--urdf", str(cartpole), "--name", "cart")
    assert r.returncode == 0, r.stderr
    assert "cart: fixed base (the root link 'slideBar' and the links fixed to it have no mass)" in r.stderr
    assert 'base = "fixed"' in (project / "models" / "cart" / "frames.toml").read_text()
    twojoint = Path(pybullet_data.getDataPath()) / "TwoJointRobot_wo_fixedJoints.urdf"
    before = tree(project)
    r = roughgen(project, "generate", "--urdf", str(twojoint), "--name", "two")
    one_line_error(r, 2, "link 'link_1'", "triangle inequality by", "--mend-inertia")
    assert tree(project) == before
    r = roughgen(project, "generate", "--urdf", str(twojoint), "--name", "two", "--mend-inertia")
    assert r.returncode == 0, r.stderr
    assert "two: mended: link 'link_1': principal moments [" in r.stderr
    assert "mend_inertia = true" in (project / "models" / "two" / "frames.toml").read_text()
    assert roughgen(project, "generate", "--check").returncode == 0


HELD_ARGS = HELD.replace('sys.exit(main(["generate"]))', "sys.exit(main(sys.argv[1:]))")


def _held(project: Path, *args: str, at: int = 3) -> subprocess.Popen:
    """``roughgen ARGS`` held at its ``at``-th rename (a swap begun, not finished) until signalled."""
    env = dict(os.environ, ROUGHGEN_ROOT=str(project), PYTHONPATH=str(project), HOLD_AT=str(at))
    proc = subprocess.Popen(
        [sys.executable, "-c", HELD_ARGS, *args], cwd=project, env=env, stderr=subprocess.PIPE, text=True
    )
    assert proc.stderr is not None
    for line in proc.stderr:
        if "held mid-swap" in line:
            return proc
    raise AssertionError(f"never held: {proc.wait(timeout=60)}")


def test_sigterm_mid_urdf_swap_exits_143_and_changes_nothing(project):
    assert roughgen(project, "generate", "--urdf", str(A1), "--name", "a1").returncode == 0
    before = tree(project)
    proc = _held(project, "generate", "--urdf", str(A1), "--name", "a1", "--frames", "FR_toe", "--force")
    proc.send_signal(signal.SIGTERM)
    assert proc.stderr is not None
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 143
    assert "Traceback" not in rest and "terminated" in rest and len(rest.strip().splitlines()) == 1, rest
    assert tree(project) == before  # models/a1 put back, no journal, no hidden folder


def test_a_killed_urdf_swap_is_put_back_by_the_next_generate(project):
    assert roughgen(project, "generate", "--urdf", str(A1), "--name", "a1").returncode == 0
    before = tree(project)
    proc = _held(project, "generate", "--urdf", str(A1), "--name", "a1", "--frames", "FR_toe", "--force")
    proc.kill()
    proc.wait(timeout=60)
    assert tree(project) != before  # the journal and the half-done swap are there
    r = roughgen(project, "generate")
    assert r.returncode == 0, r.stderr
    assert "models/a1: put back as it was before an interrupted `generate --urdf`" in r.stderr
    assert tree(project) == before


# ---- where the commands work ------------------------------------------------------------------------------


def test_a_command_outside_any_project_says_it_works_on_the_checkout(tmp_path):
    r = roughgen_in(tmp_path, "list")
    assert r.returncode == 0 and r.stderr.splitlines()[0] == (
        f"note: no roughgen.toml here or above: working on roughgen's own checkout ({ROOT})"
    )
    assert "note:" not in roughgen_in(ROOT, "list").stderr


def test_roughgen_root_at_nothing_is_one_line(tmp_path):
    r = roughgen_in(tmp_path, "build", ROUGHGEN_ROOT=str(tmp_path / "nowhere"))
    one_line_error(r, 2, f"ROUGHGEN_ROOT={tmp_path / 'nowhere'}: no such folder")


@pytest.mark.parametrize("toml", ['build = "models"', 'out = "generated/out"'])
def test_project_folders_that_overlap_are_refused(tmp_path, toml):
    (tmp_path / "roughgen.toml").write_text(f"[project]\n{toml}\n")
    before = tree(tmp_path)
    r = roughgen_in(tmp_path, "build")
    one_line_error(r, 2, "roughgen.toml: [project]", "give each its own folder")
    assert tree(tmp_path) == before


def test_build_says_when_generated_is_stale(project):
    _edit_params(project)
    r = roughgen(project, "build", "rover", "--target", "host")
    assert r.returncode == 0, r.stderr
    assert "note: generated/rover is stale (" in r.stderr and "`roughgen generate` updates it" in r.stderr


def test_sigterm_mid_deploy_leaves_no_hidden_folder(project, tmp_path):
    fw = tmp_path / "fw"
    assert roughgen(project, "deploy", "rover", "--out", str(fw)).returncode == 0
    before, outside = tree(project), tree(tmp_path)
    proc = _held(project, "deploy", "rover", "--out", str(fw), at=2)  # the old folder set aside, the new not in
    proc.send_signal(signal.SIGTERM)
    assert proc.stderr is not None
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 143 and "terminated" in rest, rest
    assert tree(project) == before and tree(tmp_path) == outside  # no .fw.rg-new-*, the earlier deploy back
