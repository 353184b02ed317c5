"""Robustness sweeps on Dask: definitions read strictly, rows replayable from their seeds, a real
scheduler and two worker processes on 127.0.0.1 giving the serial rows bit for bit, a worker killed
with ``kill -9`` mid-sweep losing nothing, and an interrupted sweep resuming with the missing rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sim.sweep import Store, SweepError, load_sweep, rows
from sim.sweep_run import probe_scheduler, run_sweep
from tests.conftest import ROOT

BIN = Path(sys.executable).parent


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


NOOP = """
[sweep]
robot = "noop"
scenario = "noop"
seed = 11
draws = {draws}
metrics = ["value", "scenario_ok"]

[[param]]
name = "sleep_s"
values = [{sleep}]
"""

ROVER = """
[sweep]
robot = "rover"
scenario = "circles"
seed = 5
metrics = ["max_abs_llt", "rollover", "wheel_liftoff_s", "max_abs_lat_err_m"]

[[param]]
name = "v_des_mps"
values = [3.0, 6.0]

[[param]]
name = "grass_mu"
low = 0.4
high = 0.9

[[param]]
name = "limiter"
values = ["off"]

[[param]]
name = "max_time_s"
values = [6.0]
"""


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (("seed = 11", "seed = 11\nspeed = 3"), "unknown key [sweep] speed"),
        (("values = [0.0]", "values = []"), "values must be a non-empty list"),
        (("values = [0.0]", "low = 2.0\nhigh = 1.0"), "low 2.0 must be below high 1.0"),
        (('metrics = ["value", "scenario_ok"]', "metrics = []"), "metrics must be a non-empty list"),
        (("draws = 3", "draws = 0"), "draws an integer in 1..10000"),
    ],
)
def test_a_bad_definition_names_the_key(tmp_path, edit, words):
    path = _write(tmp_path, "bad", NOOP.format(draws=3, sleep=0.0).replace(*edit))
    with pytest.raises(SweepError, match=words.replace("[", r"\[").replace("]", r"\]")):
        load_sweep(path)


def test_rows_and_their_seeds_do_not_depend_on_the_order_of_the_grid(tmp_path):
    a = load_sweep(_write(tmp_path, "a", ROVER))
    b = load_sweep(_write(tmp_path, "b", ROVER.replace("[3.0, 6.0]", "[6.0, 3.0]")))
    ra, rb = {r.key: r for r in rows(a)}, {r.key: r for r in rows(b)}
    assert ra.keys() == rb.keys() and len(ra) == 2
    for k in ra:
        assert ra[k].seed == rb[k].seed and ra[k].params == rb[k].params
        assert 0.4 <= ra[k].params["grass_mu"] <= 0.9  # drawn from the row's own seed


def _table(folder: Path) -> list[dict]:
    return pq.read_table(folder / "table.parquet").to_pylist()


def _row_pids(folder: Path) -> set[int]:
    """The worker pids of the rows written so far (each row file is swapped in whole)."""
    found = sorted((folder / "rows").glob("*.parquet")) if (folder / "rows").is_dir() else []
    return {pid for path in found for pid in pq.read_table(path, columns=["worker_pid"]).column(0).to_pylist()}


@pytest.fixture
def cluster(tmp_path):
    """A Dask scheduler and two workers, each its own process, on 127.0.0.1."""
    info = tmp_path / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    common = {"cwd": ROOT, "env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    sched = subprocess.Popen(
        [
            str(BIN / "dask"),
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(info),
        ],
        **common,
    )
    deadline = time.time() + 60
    while not info.is_file() and time.time() < deadline:
        time.sleep(0.2)
    address = json.loads(info.read_text())["address"]
    workers = [
        subprocess.Popen(
            [
                str(BIN / "dask"),
                "worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--name",
                f"w{k}",
            ],
            **common,
        )
        for k in range(2)
    ]
    from distributed import Client

    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=120)
    yield address, workers
    for p in [*workers, sched]:
        p.kill()
        p.wait(timeout=30)


def test_rows_on_a_scheduler_with_two_workers_equal_the_serial_rows(tmp_path, cluster):
    address, _ = cluster
    sweep = load_sweep(_write(tmp_path, "rover-mini", ROVER))
    there = run_sweep(sweep, tmp_path / "dask", workers=0, scheduler=address, progress=lambda s: None)
    here = run_sweep(sweep, tmp_path / "serial", workers=0, progress=lambda s: None)
    assert there.ran == here.ran == 2 and there.failed == here.failed == 0
    a, b = _table(tmp_path / "dask"), _table(tmp_path / "serial")
    kept = ["key", "index", "seed", "fingerprint", *[p.name for p in sweep.params], *sweep.metrics]
    assert [{k: r[k] for k in kept} for r in a] == [{k: r[k] for k in kept} for r in b]  # bit for bit
    assert len({r["worker_pid"] for r in a} - {os.getpid()}) >= 1  # it did run elsewhere


def test_a_worker_killed_mid_sweep_loses_no_row(tmp_path, cluster):
    address, workers = cluster
    sweep = load_sweep(_write(tmp_path, "noop-kill", NOOP.format(draws=16, sleep=0.4)))
    folder = tmp_path / "out"
    outcome: dict = {}
    thread = threading.Thread(
        target=lambda: outcome.update(vars(run_sweep(sweep, folder, workers=0, scheduler=address, progress=print)))
    )
    thread.start()
    # kill the first worker once it has finished a row (so it has been taking rows: on a busy machine
    # the other may take the first few alone), most likely in the middle of its next
    deadline = time.monotonic() + 120.0
    while workers[0].pid not in _row_pids(folder):
        assert time.monotonic() < deadline, "the first worker finished no row in 120 s"
        time.sleep(0.05)
    workers[0].send_signal(signal.SIGKILL)  # kill -9: no goodbye to the scheduler
    thread.join(timeout=300)
    assert outcome["ran"] == 16 and outcome["failed"] == 0
    table = _table(folder)
    assert sorted(r["index"] for r in table) == list(range(16))  # every row, once
    assert len({r["key"] for r in table}) == 16
    assert all(r["error"] is None for r in table)
    pids = {r["worker_pid"] for r in table}
    assert workers[0].pid in pids and workers[1].pid in pids  # the killed worker had been running rows


def test_an_interrupted_sweep_resumes_with_the_missing_rows_only(tmp_path):
    path = _write(tmp_path, "noop-resume", NOOP.format(draws=12, sleep=0.25))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROUGHGEN_ROOT=str(tmp_path))
    code = "import sys; from roughgen.cli import main; sys.exit(main())"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "sweep", str(path), "--workers", "0"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    rows_dir = out / "sweeps" / "noop-resume" / "rows"
    while len(list(rows_dir.glob("*.parquet")) if rows_dir.is_dir() else []) < 4:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err, err
    before = {f.name: f.stat().st_mtime_ns for f in rows_dir.glob("*.parquet")}
    assert 4 <= len(before) < 12
    sweep = load_sweep(path)
    outcome = run_sweep(sweep, out / "sweeps" / "noop-resume", workers=0, progress=lambda s: None)
    assert outcome.skipped == len(before) and outcome.ran == 12 - len(before)
    after = {f.name: f.stat().st_mtime_ns for f in rows_dir.glob("*.parquet")}
    assert all(after[n] == t for n, t in before.items())  # the rows done before were not run again
    assert sorted(r["index"] for r in _table(out / "sweeps" / "noop-resume")) == list(range(12))


def test_a_row_replays_exactly(tmp_path):
    path = _write(tmp_path, "noop-replay", NOOP.format(draws=4, sleep=0.0))
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROUGHGEN_ROOT=str(tmp_path))
    code = "import sys; from roughgen.cli import main; sys.exit(main())"
    run = [sys.executable, "-c", code, "sweep", str(path)]
    assert subprocess.run([*run, "--workers", "0"], cwd=ROOT, env=env, capture_output=True).returncode == 0
    r = subprocess.run([*run, "--replay", "2"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 0 and "row 2 replays exactly" in r.stderr, r.stderr
    shown = json.loads(r.stdout)
    assert (
        shown["replayed"]["value"] == shown["stored"]["value"] and shown["replayed"]["seed"] == shown["stored"]["seed"]
    )


def test_the_store_keeps_one_file_per_row_and_skips_rows_of_other_code(tmp_path):
    store = Store(tmp_path)
    store.write({"key": "a", "index": 0, "fingerprint": "old", "error": None, "value": 1.0})
    store.write({"key": "b", "index": 1, "fingerprint": "new", "error": None, "value": 2.0})
    store.write({"key": "c", "index": 2, "fingerprint": "new", "error": "ValueError: x", "value": None})
    assert store.done("new") == {"b"}  # a: other code; c: failed, run again
    store.write({"key": "a", "index": 0, "fingerprint": "new", "error": None, "value": 1.5})
    assert store.done("new") == {"a", "b"} and store.table().num_rows == 3


def test_the_engine_benchmark_times_rows_that_do_nothing():
    from bench.sweep_engine import markdown, measure

    eng = measure(rows=20, workers=(0, 1))
    serial, one = eng["runs"]["serial"], eng["runs"]["1 worker"]
    assert serial["runs_per_min"] > 0 and one["runs_per_min"] > 0 and "overhead_ms_per_row" in one
    assert one["wall_s"] >= one["rows_wall_s"]  # the cluster's start is in the wall time only
    assert any("runs per minute" in line for line in markdown({"sweep_engine": eng}))


@pytest.mark.parametrize(("phase", "support"), [("single", "ss"), ("double", "ds")])
def test_a_push_lies_inside_the_support_phase_it_names(phase, support):
    import numpy as np

    from sim.biped.dcm import Gait, Plan
    from sim.biped.sweep import PUSH_S, push_start

    gait = Gait()
    plan = Plan(gait, start_left=np.array([0.0, 0.1, 0.0]), start_right=np.array([0.0, -0.1, 0.0]))
    t0 = push_start(gait, phase)
    assert t0 >= 1.2
    assert all(plan.at(t).phase.startswith(support) for t in np.linspace(t0, t0 + PUSH_S, 11)[:-1])


def test_every_kept_sweep_loads_and_names_a_robot_with_sweeps():
    from sim.sweep_run import sweep_function

    kept = sorted((ROOT / "sweeps").glob("*.toml"))
    assert {p.stem for p in kept} >= {"rover-rollover", "biped-push", "sixtrack-speed", "noop"}
    for path in kept:
        sweep = load_sweep(path)
        assert callable(sweep_function(sweep.robot)) and len(rows(sweep)) >= 1


@pytest.mark.parametrize("robot", ["rover", "biped", "sixtrack"])
def test_a_robots_sweep_names_what_it_cannot_run(robot):
    from sim.sweep_run import sweep_function

    with pytest.raises(ValueError, match="sweeps scenario"):
        sweep_function(robot)("moon", {}, 1)
    with pytest.raises(SweepError, match="has no sweeps"):
        sweep_function("hovercraft")


def test_an_unknown_sweep_is_one_line_and_exit_2(capsys):
    from roughgen.cli import main

    assert main(["sweep", "no-such-sweep"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no sweep definition" in err[0] and "no-such-sweep.toml" in err[0]


def test_a_map_is_not_part_of_what_its_rows_depend_on():
    from sim.fingerprint import run_sources

    for robot in ("rover", "biped", "sixtrack"):
        files = {p.name for p in run_sources(f"sim.{robot}.sweep")}
        assert "sweep.py" in files and "sweep_maps.py" not in files, robot


def test_a_rows_fingerprint_covers_the_robots_generated_c_and_the_flags(monkeypatch):
    from codegen.targets import host
    from sim.sweep import fingerprint

    first = fingerprint("sim.rover.sweep", "rover")
    assert fingerprint("sim.rover.sweep", "rover") == first
    assert fingerprint("sim.rover.sweep", "biped") != first  # another model's C
    monkeypatch.setattr(host, "CFLAGS", [*host.CFLAGS, "-ffast-math"])
    assert fingerprint("sim.rover.sweep", "rover") != first


# --- the store follows the definition ------------------------------------------------------------------

GRID = """
[sweep]
robot = "noop"
scenario = "noop"
seed = 3
metrics = [{metrics}]

[[param]]
name = "sleep_s"
values = [0.0]

[[param]]
name = "label"
values = [{labels}]
"""


def _run_grid(tmp_path: Path, labels: str, metrics: str = '"value"') -> tuple[list[dict], list[str]]:
    said: list[str] = []
    sweep = load_sweep(_write(tmp_path, "grid", GRID.format(labels=labels, metrics=metrics)))
    outcome = run_sweep(sweep, tmp_path / "out", workers=0, progress=said.append)
    table = _table(tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert outcome.total == len(rows(sweep)) == len(table) == summary["total"]
    assert {r["key"] for r in table} == {r.key for r in rows(sweep)}  # exactly the definition's rows
    assert sorted(r["index"] for r in table) == list(range(len(table)))
    return table, said


def test_the_table_holds_exactly_the_rows_of_the_current_definition(tmp_path):
    table, _ = _run_grid(tmp_path, "1.0, 2.0, 3.0, 4.0")
    assert [r["label"] for r in table] == [1.0, 2.0, 3.0, 4.0]
    table, said = _run_grid(tmp_path, "1.0, 2.0")  # shrinks: the two others set aside, said in one line
    assert [r["label"] for r in table] == [1.0, 2.0]
    assert any("the definition changed: 2 rows of an earlier one set aside in" in s for s in said), said
    assert len(list((tmp_path / "out" / "aside").rglob("*.parquet"))) == 2
    assert any("2 done before, 0 to run" in s for s in said), said
    table, said = _run_grid(tmp_path, "1.0, 2.0, 5.0")  # grows: only the new row runs
    assert [r["label"] for r in table] == [1.0, 2.0, 5.0] and any("2 done before, 1 to run" in s for s in said)
    table, said = _run_grid(tmp_path, '"a", "b"')  # changes type: no ArrowTypeError, no manual delete
    assert [r["label"] for r in table] == ["a", "b"]
    table, said = _run_grid(tmp_path, '"a", "b"', metrics='"value", "scenario_ok"')  # other metrics: rerun
    assert all(r["scenario_ok"] is True for r in table) and any("0 done before, 2 to run" in s for s in said)


def test_values_of_mixed_types_are_refused_when_the_definition_is_read(tmp_path):
    with pytest.raises(SweepError, match=r"param 'label': values \[0.0, -1.0, 'abc'\] mix numbers and names"):
        load_sweep(_write(tmp_path, "grid", GRID.format(labels='0.0, -1.0, "abc"', metrics='"value"')))


def test_a_misspelt_metric_stops_the_sweep_naming_the_nearest(tmp_path):
    sweep = load_sweep(_write(tmp_path, "grid", GRID.format(labels="1.0", metrics='"valeu"')))
    with pytest.raises(SweepError) as info:
        run_sweep(sweep, tmp_path / "out", workers=0, progress=lambda s: None)
    assert str(info.value) == (
        "sweep 'grid': metric 'valeu' is not one robot 'noop' returns for scenario 'noop' (did you mean 'value'?)"
    )
    assert not (tmp_path / "out" / "rows").is_dir() or not list((tmp_path / "out" / "rows").glob("*.parquet"))


# --- schedulers that are not Dask, and Ctrl-C ---------------------------------------------------------------


@pytest.fixture
def http_server():
    """An HTTP server on 127.0.0.1: it answers, but it is not Dask."""
    import http.server

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


def test_a_scheduler_that_is_not_dask_is_one_line_within_seconds(tmp_path, http_server):
    sweep = load_sweep(_write(tmp_path, "grid", GRID.format(labels="1.0", metrics='"value"')))
    t0 = time.perf_counter()
    with pytest.raises(SweepError, match=rf"no Dask scheduler at {http_server} \(it sent nothing within 1 s"):
        probe_scheduler(http_server, timeout=1.0)
    with pytest.raises(SweepError, match=r"no Dask scheduler at tcp://127\.0\.0\.1:1 "):
        run_sweep(sweep, tmp_path / "out", workers=0, scheduler="tcp://127.0.0.1:1", progress=lambda s: None)
    with pytest.raises(SweepError, match="give tcp://HOST:PORT"):
        probe_scheduler("tcp://nowhere")
    with pytest.raises(SweepError, match=r"no Dask scheduler at tcp://10\.255\.255\.1:8786 \("):
        probe_scheduler("tcp://10.255.255.1:8786", timeout=1.0)  # unroutable: a time-out or "unreachable"
    assert time.perf_counter() - t0 < 30  # not a hang (generous: this only rules out waiting for ever)


def test_a_real_scheduler_passes_the_probe(cluster):
    address, _ = cluster
    probe_scheduler(address)


def test_ctrl_c_to_a_local_cluster_sweep_is_one_line(tmp_path):
    path = _write(tmp_path, "noop-int", NOOP.format(draws=40, sleep=0.2))
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROUGHGEN_ROOT=str(tmp_path))
    code = "import sys; from roughgen.cli import main; sys.exit(main())"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "sweep", str(path), "--workers", "2"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job is
    )
    rows_dir = tmp_path / "out" / "sweeps" / "noop-int" / "rows"
    deadline = time.time() + 120
    while len(list(rows_dir.glob("*.parquet")) if rows_dir.is_dir() else []) < 2 and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: every process of the group gets it
    _, err = proc.communicate(timeout=120)
    # progress and PyBullet's banner (printed by its C library in each process on import) aside
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(("sweep noop-int:", "pybullet build"))]
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert len(lines) == 1 and "interrupted" in lines[0], err
