"""The CLI (list, eval on both backends, errors) and the Cortex-M4 target under QEMU."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

import numpy as np
import pytest

from base import paths
from base.contract import LOOP_HEADER, QP_PARTS
from codegen.contract_c import write_header
from codegen.targets import STRICT, host
from codegen.targets.cortex_m4.deploy import DeployError, deploy
from codegen.targets.cortex_m4.run import cross_flags
from roughgen import report as write
from tests.conftest import CONTROLLED, TICKED, needs_qemu, record, roughgen_in


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "roughgen.cli", *args], capture_output=True, text=True)


def test_list_json():
    r = cli("list", "--json")
    assert r.returncode == 0
    data = json.loads(r.stdout)
    fns = data["sixtrack"]["functions"]
    assert fns["jac_system"]["outputs"][0]["shape"] == [18, 14]
    assert data["sixtrack"]["controllers"]["ctrl"]["c_step"] == "sixtrack_ctrl_step"


def test_eval_casadi_and_c_agree():
    theta = np.random.default_rng(3).uniform(-1, 1, 12).tolist()
    inputs = json.dumps({"theta": theta, "rpy": [0.1, -0.2, 0.3], "rho": [0.1, -0.1]})
    a = json.loads(cli("eval", "sixtrack", "jac_system", "--inputs", inputs, "--backend", "casadi").stdout)
    b = json.loads(cli("eval", "sixtrack", "jac_system", "--inputs", inputs, "--backend", "c").stdout)
    assert np.shape(a["J"]) == (18, 14)
    np.testing.assert_allclose(a["J"], b["J"], rtol=1e-12, atol=1e-14)


def test_errors_are_one_line():
    for args in (
        ["eval", "sixtrack", "jac_system", "--inputs", "{bad"],
        ["eval", "sixtrack", "nope", "--inputs", "{}"],
        ["eval", "sixtrack", "end_points_body", "--inputs", '{"theta": [1, 2]}', "--backend", "c"],
        ["generate", "nomodel"],
        ["report", "--started", "12"],  # 1970: not when a demo began; nothing is written
    ):
        r = cli(*args)
        assert r.returncode != 0
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("roughgen: error:"), r.stderr


def test_report_head_gives_the_demo_duration(tmp_path, monkeypatch):
    import time

    from roughgen import report

    line = report.duration_line(9 * 60 + 43.4, 2)
    assert "took 9 min 43 s on 2 cores" in line and "set-up included" in line
    assert "took 0 min 05 s," in report.duration_line(5.0, None)
    # the whole report, on an out/ where nothing has run: the line when make passes its start, none without
    monkeypatch.setattr(paths, "out_dir", lambda: tmp_path)
    head = report.write_report(time.time() - 65.0).read_text().splitlines()[:6]
    assert any(line.startswith("This `make demo` took 1 min 0") for line in head), head
    assert "make demo` took" not in report.write_report().read_text()


def test_host_loop_counts_deadline_misses(tmp_path):
    src = tmp_path / "t.c"
    src.write_text(
        '#include "rg_loop.h"\n#include <stdio.h>\n'
        # odd ticks overrun a 10 ms period by 15 ms; even ticks are instant (robust to scheduler noise)
        "static int tick(void *c, uint32_t k) { (void)c; if (k % 2) { uint32_t t = rg_port_now_us() + 25000;"
        " while ((int32_t)(t - rg_port_now_us()) > 0) {} } return (int)(k == 5); }\n"
        "int main(void) { rg_loop l; rg_loop_init(&l, 10000); rg_loop_run(&l, 10, tick, 0);"
        ' printf("%u %u %u\\n", l.deadline_misses, l.status_count[0], l.status_count[1]); return 0; }\n'
    )
    rt = paths.runtime_c_dir()
    exe = tmp_path / "t"
    subprocess.run(
        [
            host.CC,
            *STRICT,
            f"-I{rt}",
            f"-I{write_header(tmp_path / 'contract', LOOP_HEADER)}",
            str(src),
            str(rt / "rg_loop.c"),
            str(rt / "host" / "port.c"),
            "-o",
            str(exe),
        ],
        check=True,
    )
    misses, ok, bad = map(int, subprocess.run([str(exe)], capture_output=True, text=True).stdout.split())
    assert misses == 5 and ok == 9 and bad == 1


@needs_qemu
@pytest.mark.parametrize("name", CONTROLLED)
def test_run_target_single_matches_host_double(name):
    r = cli("run-target", name, "--vectors", "20")
    assert r.returncode == 0, r.stderr
    report = json.loads((paths.out_dir() / "deploy" / name / "report.json").read_text())
    assert report["max_rel_err"] <= 1e-4
    assert report["status_mismatches"] == 0 and report["statuses_target"]["bad_input"] == 1
    assert report["flash_bytes"] > 0 and report["ram_bytes"] > 0 and report["instr_per_step"] > 1000
    record("run_target" if name == "sixtrack" else f"run_target_{name}", report)


@needs_qemu
def test_run_target_runs_one_generated_function_on_its_own(tmp_path):
    """``--function``: the biped's step adjuster on its own golden vectors, single on the target against
    double on the host; a NaN input passes through the same on both, and a replay cannot be given."""
    r = cli("run-target", "biped", "--function", "step_adjust", "--vectors", "20")
    assert r.returncode == 0, r.stderr
    report = json.loads((paths.out_dir() / "deploy" / "biped-step_adjust" / "report.json").read_text())
    assert report["function"] == "step_adjust" and report["vectors"] == 20
    assert report["status_mismatches"] == 0 and report["max_rel_err"] <= 1e-4
    assert report["instr_per_step"] > 1000
    record("run_target_biped_step_adjust", report)
    bad = cli("run-target", "biped", "--function", "no_such", "--vectors", "5")
    assert bad.returncode != 0 and "no input sampler for 'no_such'" in bad.stderr


#: Single vs double for a QP-solving tick: the solver's active set and conditioning set the bound.
TICK_BOUND = 5e-2


@needs_qemu
@pytest.mark.parametrize("name", TICKED)
def test_run_target_tick_single_within_bound(name, tmp_path, monkeypatch):
    """A hand-written tick (the biped's WBC: assembly, solve, torques) on the target against host double;
    the NaN vector takes the fallback (status 5) on both."""
    r = cli("run-target", name, "--vectors", "20", "--replay", "400")
    assert r.returncode == 0, r.stderr
    report = json.loads((paths.out_dir() / "deploy" / name / "report.json").read_text())
    assert report["max_rel_err"] <= TICK_BOUND
    assert report["status_mismatches"] == 0 and report["statuses_target"]["ok"] == 19
    assert report["flash_bytes"] > 0 and report["ram_bytes"] > 0 and report["instr_per_step"] > 1000
    # the walk's logged ticks, replayed in order: every one solved on both sides, warm-started (one
    # iteration in the median), the probe (the QP's data) a part of the tick
    warm = report["replay"]
    assert warm["ticks"] == 400 and warm["ok"] == 400 and warm["status_mismatches"] == 0
    assert warm["max_rel_err"] <= TICK_BOUND
    assert warm["counters"]["qp_iterations"]["median"] == 1 and warm["counters"]["qp_iterations"]["max"] > 1
    assert 1000 < warm["probe_instr"]["median"] < warm["instr_per_tick"]["median"]
    # the solver's parts, timed inside the tick: each took time, the iterations and the setup ran on
    # every tick, and the parts with the probe and the rest make the tick (medians of parts need not add
    # up exactly: within a tenth)
    parts = {p["part"]: p for p in warm["parts_instr"]}
    assert [p["part"] for p in warm["parts_instr"]] == [f"rg_qp {n.lower()}" for n, _ in QP_PARTS] + ["rest"]
    assert all(p["median"] > 0 for p in parts.values()), parts
    whole = warm["probe_instr"]["median"] + sum(p["median"] for p in parts.values())
    assert abs(whole - warm["instr_per_tick"]["median"]) <= 0.1 * warm["instr_per_tick"]["median"], parts
    record(f"run_target_{name}", report)
    # the report's warm-tick table gives these figures, and the shares of the tick
    (tmp_path / "deploy" / name).mkdir(parents=True)
    (tmp_path / "deploy" / name / "report.json").write_text(json.dumps(report))
    monkeypatch.setattr(paths, "out_dir", lambda: tmp_path)
    text = write.write_report().read_text()
    row = f"| {warm['instr_per_tick']['median']} / {warm['instr_per_tick']['mean']} / {warm['instr_per_tick']['max']} |"
    assert f"Warm ticks: the {name}'s 400 consecutive ticks" in text and row in text, text[:1500]
    tick, probe = warm["instr_per_tick"]["median"], warm["probe_instr"]["median"]
    its = warm["counters"]["qp_iterations"]
    assert f"| {tick - probe} | {its['median']} / {its['max']} |" in text, text[:1500]
    assert f"{100 * (tick - probe) / tick:.0f} % of the median tick is rg_qp_solve" in text, text[:1500]
    it = parts["rg_qp iter"]
    assert f"| rg_qp iter | {it['median']} | {it['mean']} | {it['max']} |" in text, text[:3000]


def test_replayed_ticks_of_the_wrong_shape_are_refused_before_writing(tmp_path):
    """A replayed tick whose input has the wrong size is a clear error, and no folder is written."""
    good = {"q": np.zeros(19), "v": np.zeros(18), "tau_prev": np.zeros(12)}
    with pytest.raises(DeployError, match="replayed tick 0: input 'ref'"):
        deploy("biped", tmp_path / "project", n_vectors=2, replay=[{**good, "ref": np.zeros(3)}])
    assert not (tmp_path / "project").exists()


@pytest.mark.parametrize("precision", ["single", "double"])
def test_seeded_cross_objects_have_the_makefiles_flags(tmp_path, precision):
    """run-target puts the generated objects where the deploy Makefile builds them; they must be compiled
    with exactly the Makefile's flags, or make would link objects it did not mean to build."""
    project = deploy("rover", tmp_path / "project", precision=precision, n_vectors=4)
    obj = "build/generated/rover_llt.o"
    dry = subprocess.run(
        ["make", "-n", "-C", str(project), f"PRECISION={precision}", obj], capture_output=True, text=True, check=True
    ).stdout
    line = next(ln for ln in dry.splitlines() if ln.endswith(f"-o {obj}"))
    words = shlex.split(line)
    made = [w if not w.startswith("-I") else f"-I{project / w[2:]}" for w in words[1 : words.index("-c")]]
    assert sorted(made) == sorted(cross_flags(project, precision))


def test_the_report_tables_the_checks_the_suite_recorded(tmp_path, monkeypatch):
    from roughgen import report

    monkeypatch.setattr(paths, "out_dir", lambda: tmp_path)
    (tmp_path / "checks").mkdir()
    figures = {"inputs_per_function": 1000, "max_rel_err": {"ctrl": 1.5e-13, "llt": 0.0}, "ticks": [1, 2]}
    (tmp_path / "checks" / "c_vs_casadi_double.json").write_text(json.dumps(figures))
    text = report.write_report().read_text()
    assert "```json" not in text
    table = text.split("### c_vs_casadi_double", 1)[1]
    for row in ("| inputs_per_function | 1000 |", "| max_rel_err.ctrl | 1.5e-13 |", "| max_rel_err.llt | 0 |"):
        assert row in table, table[:500]
    assert "| ticks | 1, 2 |" in table


@pytest.mark.parametrize("backend", ["casadi", "c"])
def test_eval_reads_a_file_and_a_matrix_flat_in_row_major_order(tmp_path, backend):
    rng = np.random.default_rng(3)
    jt = rng.normal(size=(18, 8))
    nested = {"Jt": jt.tolist(), "eps": 1e-3, "lambda_max": 0.1}
    path = tmp_path / "inputs.json"
    path.write_text(json.dumps({**nested, "Jt": jt.ravel().tolist()}))  # flat, row-major
    a = json.loads(cli("eval", "sixtrack", "dls_pinv", "--inputs", json.dumps(nested), "--backend", backend).stdout)
    b = json.loads(cli("eval", "sixtrack", "dls_pinv", "--inputs", f"@{path}", "--backend", backend).stdout)
    assert a == b and np.shape(a["Jp"]) == (8, 18)


@pytest.mark.parametrize("backend", ["casadi", "c"])
@pytest.mark.parametrize(
    ("inputs", "words"),
    [
        ('{"theta": [1, 2], "rpy": [0, 0, 0], "rho": [0, 0]}', "input 'theta' has shape [2], expected 12 numbers"),
        ('{"rpy": [0, 0, 0], "rho": [0, 0]}', "missing ['theta']"),
        ("@/nonexistent/inputs.json", "cannot read it"),
    ],
)
def test_every_eval_input_error_is_one_line_and_exit_2(backend, inputs, words):
    r = cli("eval", "sixtrack", "jac_system", "--inputs", inputs, "--backend", backend)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr


def test_targets_are_objects_behind_one_protocol(tmp_path):
    """Each registered target is a Target under its own name; a step it does not have is one line."""
    from codegen.targets.registry import TARGETS, target
    from codegen.targets.target import Target, UnsupportedError

    assert sorted(TARGETS) == ["cortex-m4", "host"]
    assert all(isinstance(t, Target) and t.name == name for name, t in TARGETS.items())
    with pytest.raises(UnsupportedError, match="target 'host' has no deploy folder"):
        target("host").deploy("rover", tmp_path / "d", precision="single")
    with pytest.raises(UnsupportedError, match="target 'cortex-m4' runs no sanitizer fuzz"):
        target("cortex-m4").fuzz("rover", tmp_path / "f", iterations=1, seed=1, precision="double", mdef=None)  # type: ignore[arg-type]
    r = roughgen_in(tmp_path, "deploy", "rover", "--target", "host", "--out", str(tmp_path / "d"))
    assert r.returncode == 2 and "has no deploy folder" in r.stderr and not (tmp_path / "d").exists(), r.stderr
    r = roughgen_in(tmp_path, "build", "--target", "gpu")
    assert r.returncode == 2 and "unknown target 'gpu' (choose from host, cortex-m4)" in r.stderr, r.stderr
    assert "building" not in r.stderr  # refused before anything is said or built
