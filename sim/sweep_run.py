"""Running a sweep's rows: serially, on a local Dask cluster (one worker process per core), or on an
existing Dask scheduler; rows stored as they finish, a re-run resuming where the last one stopped.

Dask does the distributing, the retrying of a dead worker's rows and the collecting; this module
only turns rows into tasks and results into Parquet rows (:class:`sim.sweep.Store`). The results
are written by this process alone, one file per row, so a row is never lost or written twice.
"""

from __future__ import annotations

import difflib
import json
import logging
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from distributed import Client, LocalCluster, as_completed

from base.owned import write_file
from sim.robots import ROBOTS
from sim.sweep import Row, Store, Sweep, SweepError, fingerprint, rows

Progress = Callable[[str], None]


def noop(scenario: str, params: dict, seed: int) -> dict:
    """The sweep of nothing: a seeded draw after ``sleep_s`` (the engine's own cost per row, and tests)."""
    time.sleep(float(params.get("sleep_s", 0.0)))
    return {"value": float(np.random.default_rng(seed).uniform()), "scenario_ok": scenario == "noop"}


def sweep_function(robot: str) -> Callable[[str, dict, int], dict]:
    """The robot's row function (``noop``: :func:`noop`)."""
    if robot == "noop":
        return noop
    known = sorted(n for n, r in ROBOTS.items() if r.sweep is not None)
    if robot not in ROBOTS or ROBOTS[robot].sweep is None:
        raise SweepError(f"robot '{robot}' has no sweeps (known: {', '.join([*known, 'noop'])})")
    fn = ROBOTS[robot].sweep
    assert fn is not None
    return fn


def execute(robot: str, scenario: str, params: dict, seed: int, metrics: tuple[str, ...]) -> dict:
    """One row, where it runs (a worker): the kept metrics and the wall time, or the error's text."""
    t0 = time.perf_counter()
    checked: dict = {}
    try:
        result = sweep_function(robot)(scenario, params, seed)
        kept, error = {m: result.get(m) for m in metrics}, None
        if any(m not in result for m in metrics):  # a misspelt metric: the sweep stops (run_sweep)
            checked = {MISSING: [m for m in metrics if m not in result], RETURNS: sorted(result)}
    except Exception as exc:  # a row that fails is a row of the table, not the end of the sweep
        kept, error = dict.fromkeys(metrics), f"{type(exc).__name__}: {exc}"
    wall = round(time.perf_counter() - t0, 4)
    return {**kept, "error": error, "wall_s": wall, "worker_pid": os.getpid(), **checked}


#: What :func:`execute` adds when the row returns no value for a metric of the definition.
MISSING, RETURNS = "_missing_metrics", "_returned"


def check_metrics(sweep: Sweep, result: dict) -> None:
    """Raise :class:`SweepError` naming the first metric the row did not return (and the nearest it did)."""
    missing = result.get(MISSING)
    if not missing:
        return
    returned = result[RETURNS]
    close = difflib.get_close_matches(missing[0], returned, n=1, cutoff=0.5)
    hint = f"did you mean '{close[0]}'?" if close else f"it returns {', '.join(returned)}"
    raise SweepError(
        f"sweep '{sweep.name}': metric '{missing[0]}' is not one robot '{sweep.robot}' returns for scenario "
        f"'{sweep.scenario}' ({hint})"
    )


@dataclass
class Outcome:
    """What a run of the sweep did."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    table: Path


def _record(sweep: Sweep, row: Row, fp: str, result: dict) -> dict:
    clash = set(row.params) & set(result)
    if clash:
        raise SweepError(f"sweep '{sweep.name}': {', '.join(sorted(clash))} is both a parameter and a result")
    return {"key": row.key, "index": row.index, "seed": row.seed, "fingerprint": fp, **row.params, **result}


def _eta(done: int, total: int, elapsed: float) -> str:
    if done == 0:
        return "?"
    m, s = divmod(round(elapsed / done * (total - done)), 60)
    return f"{m} min {s:02d} s"


def _results(sweep: Sweep, todo: list[Row], workers: int, scheduler: str | None) -> Iterator[tuple[Row, dict]]:
    args = (sweep.robot, sweep.scenario)
    if not todo:
        return
    if scheduler is None and workers == 0:  # serial: for debugging, and the reference the others equal
        for row in todo:
            yield row, execute(*args, row.params, row.seed, sweep.metrics)
        return
    cluster = None
    if scheduler is None:
        # the workers start with Ctrl-C ignored (an ignored signal stays ignored in a child): Ctrl-C in the
        # terminal reaches every process of the group, and only this one should answer it, by closing them
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
        try:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address="127.0.0.1:0",
                silence_logs=logging.CRITICAL,  # a worker that heartbeats into a closing cluster logs ERROR
            )
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
    else:
        probe_scheduler(scheduler)
    try:
        with Client(cluster if cluster is not None else scheduler, timeout=30) as client:
            by_key = {f"{sweep.name}-{row.key}": row for row in todo}
            futures = [
                client.submit(execute, *args, row.params, row.seed, sweep.metrics, key=key, pure=False)
                for key, row in by_key.items()
            ]
            for fut in as_completed(futures):
                yield by_key[fut.key], fut.result()
    finally:
        if cluster is not None:
            cluster.close()


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


#: How long a scheduler has to answer: connect, then send Dask's handshake (it speaks first).
PROBE_S = 5.0


def probe_scheduler(address: str, timeout: float = PROBE_S) -> None:
    """Raise :class:`SweepError` unless a Dask scheduler answers at ``address`` (``tcp://host:port`` or
    ``host:port``) within ``timeout``: a Dask scheduler sends its handshake first (a length-prefixed
    message naming its ``compression``); anything else, or silence, is one line."""
    rest = address.removeprefix("tcp://")
    if "://" in rest:
        return  # another transport (tls, ucx): the client's own time-out applies
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        raise SweepError(f"--scheduler {address}: give tcp://HOST:PORT")
    try:
        got = _first_bytes(host.strip("[]"), int(port), timeout)
    except TimeoutError:
        raise SweepError(f"no Dask scheduler at {address} (no answer within {timeout:g} s)") from None
    except OSError as exc:
        raise SweepError(f"no Dask scheduler at {address} ({exc.strerror or exc})") from None
    size = int.from_bytes(got[:8], "little") if len(got) >= 8 else 0
    if not (0 < size < 1 << 20 and b"compression" in got):
        what = f"it answered {got[:24]!r}" if got else f"it sent nothing within {timeout:g} s"
        raise SweepError(f"no Dask scheduler at {address} ({what}: not Dask's handshake)")


def _first_bytes(host: str, port: int, timeout: float) -> bytes:
    """Up to 64 bytes the server at ``host:port`` sends unasked within ``timeout``."""
    data = b""
    with socket.create_connection((host, port), timeout=timeout) as sock:
        sock.settimeout(timeout)
        try:
            while len(data) < 64:
                chunk = sock.recv(64 - len(data))
                if not chunk:
                    break
                data += chunk
        except TimeoutError:
            pass
    return data


def run_sweep(
    sweep: Sweep, folder: Path, *, workers: int, scheduler: str | None = None, progress: Progress = print
) -> Outcome:
    """Run every row not already done with this code; store each as it finishes; consolidate."""
    fp = fingerprint(sweep_function(sweep.robot).__module__, sweep.robot)
    store = Store(folder)
    every = rows(sweep)
    keys = {r.key for r in every}
    moved, aside = store.set_aside(keys)
    if moved:
        progress(f"sweep {sweep.name}: the definition changed: {moved} rows of an earlier one set aside in {aside}")
    done = store.done(fp, keys)
    todo = [r for r in every if r.key not in done]
    where = scheduler or (f"a local cluster of {workers} workers" if workers else "this process")
    progress(f"sweep {sweep.name}: {len(every)} rows, {len(done)} done before, {len(todo)} to run on {where}")
    t0, ran, failed = time.perf_counter(), 0, 0
    last = 0.0
    for row, result in _results(sweep, todo, workers, scheduler):
        check_metrics(sweep, result)
        store.write(_record(sweep, row, fp, result))
        ran += 1
        failed += result["error"] is not None
        now = time.perf_counter()
        if now - last > 1.0 or ran == len(todo):
            last = now
            eta = _eta(ran, len(todo), now - t0)
            progress(f"sweep {sweep.name}: {ran}/{len(todo)} done, {failed} failed, ETA {eta}")
    table = store.table(every)
    path = store.consolidate(table)
    kept = table.to_pylist()
    robot = ROBOTS.get(sweep.robot)
    pictures = []
    if robot is not None and robot.sweep_maps is not None:
        pictures = robot.sweep_maps(sweep.scenario, kept, folder)
        for picture in pictures:
            progress(f"sweep {sweep.name}: {picture}")
    outcome = Outcome(len(every), len(done), ran, failed, round(time.perf_counter() - t0, 2), path)
    summary = vars(outcome) | {"table": path.name, "where": where, "maps": [p.name for p in pictures]}
    summary["rows_failed"] = sum(r["error"] is not None for r in kept)
    summary["rows_compute_s"] = round(sum(r["wall_s"] for r in kept), 1)  # every row's own time, resumed or not
    write_file(folder / "summary.json", json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return outcome


def replay(sweep: Sweep, folder: Path, index: int) -> tuple[dict, dict | None, bool]:
    """Row ``index`` run again here, the stored row (``None`` if it was never run), and whether every
    metric came out the same."""
    every = rows(sweep)
    if not 0 <= index < len(every):
        raise SweepError(f"sweep '{sweep.name}' has rows 0..{len(every) - 1}, not {index}")
    row = every[index]
    fresh = execute(sweep.robot, sweep.scenario, row.params, row.seed, sweep.metrics)
    check_metrics(sweep, fresh)
    stored = None
    table = Store(folder).table(every)
    if table.num_rows:
        match = [r for r in table.to_pylist() if r["key"] == row.key]
        stored = match[0] if match else None
    same = stored is not None and all(fresh[m] == stored.get(m) for m in sweep.metrics)
    return {"params": row.params, "seed": row.seed, **fresh}, stored, same
