"""Robustness sweeps: one scenario run over a grid and seeded draws of its uncertain parameters.

A sweep is data, ``sweeps/<name>.toml``::

    [sweep]
    robot = "rover"                 # a simulated robot of sim.robots with a sweep function
    scenario = "circles"            # what its sweep function runs
    seed = 7                        # the base seed; each row's seed is derived from it and the row
    draws = 1                       # Monte-Carlo draws per grid point (default 1)
    metrics = ["max_abs_llt", "rollover"]

    [[param]]                       # a grid: every value
    name = "v_des_mps"
    values = [3.0, 4.0, 5.0]

    [[param]]                       # a draw: uniform in [low, high], one per draw
    name = "grass_mu"
    low = 0.3
    high = 0.8

Each row is a pure function of (scenario, parameters, seed, code fingerprint): its seed comes from
the base seed, its parameters and its draw, so any row replays exactly. The rows are run serially,
on a local Dask cluster, or on an existing one (:mod:`sim.sweep_run`), and stored one Parquet file
per row under ``out/sweeps/<name>/rows/`` (:class:`Store`).

A row's key covers everything its result depends on but the code (the robot, the scenario, its
parameters, drawn ones included, its seed and the metrics kept), so the table holds exactly the rows
the definition makes: a row whose definition changed is set aside (``aside/``), not mixed in.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from base.errors import RoughgenError
from base.owned import staged_file
from sim.fingerprint import run_fingerprint


class SweepError(RoughgenError, ValueError):
    """A sweep definition that cannot be run, named by its file and key."""


@dataclass(frozen=True)
class Param:
    """A varied parameter: a grid (``values``) or a uniform draw in ``[low, high]``."""

    name: str
    values: tuple[float | str, ...] = ()
    low: float | None = None
    high: float | None = None
    unit: str = ""

    @property
    def drawn(self) -> bool:
        return not self.values


@dataclass(frozen=True)
class Sweep:
    name: str
    robot: str
    scenario: str
    seed: int
    draws: int
    metrics: tuple[str, ...]
    params: tuple[Param, ...]


_SWEEP_KEYS = {"robot", "scenario", "seed", "draws", "metrics", "doc"}
_PARAM_KEYS = {"name", "values", "low", "high", "unit"}


def _param(where: str, t: dict) -> Param:
    bad = sorted(set(t) - _PARAM_KEYS)
    if bad or not isinstance(t.get("name"), str):
        raise SweepError(f"{where}: a [[param]] needs a name and takes only {', '.join(sorted(_PARAM_KEYS))}")
    name = t["name"]
    if "values" in t:
        values = t["values"]
        ok = isinstance(values, list) and values and all(isinstance(v, (int, float, str)) for v in values)
        if not ok or any(isinstance(v, float) and not math.isfinite(v) for v in values) or {"low", "high"} & set(t):
            raise SweepError(f"{where}: param '{name}': values must be a non-empty list of numbers or names")
        kinds = {"name" if isinstance(v, str) else "number" for v in values}
        if len(kinds) > 1 or any(isinstance(v, bool) for v in values):
            raise SweepError(f"{where}: param '{name}': values {values} mix numbers and names (give one kind)")
        return Param(name, tuple(values), unit=str(t.get("unit", "")))
    low, high = t.get("low"), t.get("high")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (low, high)):
        raise SweepError(f"{where}: param '{name}': give values = [...], or finite low and high")
    if not low < high:  # type: ignore[operator]
        raise SweepError(f"{where}: param '{name}': low {low} must be below high {high}")
    return Param(name, (), float(low), float(high), str(t.get("unit", "")))  # type: ignore[arg-type]


def load_sweep(path: Path) -> Sweep:
    """``sweeps/<name>.toml``, read strictly: every problem names the file and the key."""
    where = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"no sweep definition {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{where}: {exc}") from None
    sweep, params = data.get("sweep"), data.get("param", [])
    if not isinstance(sweep, dict) or set(data) - {"sweep", "param"} or not isinstance(params, list):
        raise SweepError(f"{where}: needs a [sweep] table and [[param]] tables, nothing else")
    bad = sorted(set(sweep) - _SWEEP_KEYS)
    if bad:
        raise SweepError(f"{where}: unknown key [sweep] {bad[0]} (known: {', '.join(sorted(_SWEEP_KEYS))})")
    for key in ("robot", "scenario"):
        if not isinstance(sweep.get(key), str):
            raise SweepError(f"{where}: [sweep] {key} must be a name")
    seed, draws, metrics = sweep.get("seed", 0), sweep.get("draws", 1), sweep.get("metrics")
    if not isinstance(seed, int) or isinstance(seed, bool) or not isinstance(draws, int) or not 1 <= draws <= 10_000:
        raise SweepError(f"{where}: [sweep] seed must be an integer and draws an integer in 1..10000")
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise SweepError(f"{where}: [sweep] metrics must be a non-empty list of metric names")
    ps = tuple(_param(where, t) for t in params)
    names = [p.name for p in ps]
    if len(set(names)) != len(names) or not ps:
        raise SweepError(f"{where}: give at least one [[param]], each name once")
    return Sweep(path.stem, sweep["robot"], sweep["scenario"], seed, draws, tuple(metrics), ps)


@dataclass(frozen=True)
class Row:
    """One run of a sweep: its key (stable across runs of the sweep), parameters and seed."""

    key: str
    index: int
    params: dict[str, float | str]
    seed: int


def row_seed(base: int, grid: dict[str, float | str], draw: int) -> int:
    """A row's seed from the base seed, its grid point and its draw (independent of the row order)."""
    text = json.dumps([base, sorted(grid.items()), draw], sort_keys=True)
    return int(hashlib.sha256(text.encode()).hexdigest()[:15], 16)


def rows(sweep: Sweep) -> list[Row]:
    """Every row: the grid's product, times ``draws`` seeded draws of the drawn parameters."""
    grid = [p for p in sweep.params if not p.drawn]
    drawn = [p for p in sweep.params if p.drawn]
    out: list[Row] = []
    for point in itertools.product(*(p.values for p in grid)):
        at = dict(zip((p.name for p in grid), point, strict=True))
        for draw in range(sweep.draws):
            seed = row_seed(sweep.seed, at, draw)
            rng = np.random.default_rng(seed)
            params = at | {p.name: float(rng.uniform(p.low or 0.0, p.high or 0.0)) for p in drawn}
            what = [sweep.robot, sweep.scenario, sorted(params.items()), seed, list(sweep.metrics)]
            key = hashlib.sha256(json.dumps(what).encode()).hexdigest()[:16]
            out.append(Row(key, len(out), params, seed))
    return out


def fingerprint(module: str, robot: str) -> str:
    """What a row's result depends on (:func:`sim.fingerprint.run_fingerprint`): the modules its sweep
    function's ``module`` imports and the data beside them, the robot's generated C (a robot's model has
    its name), the compiler and flags, the pins."""
    return run_fingerprint(module, robot)


class Store:
    """The rows of one sweep: ``rows/<key>.parquet``, each written to a private name and renamed, so a
    reader sees a row whole or not at all, and a row is never there twice."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.rows_dir = folder / "rows"

    def _files(self, keys: set[str] | None) -> list[Path]:
        files = sorted(self.rows_dir.glob("*.parquet")) if self.rows_dir.is_dir() else []
        return [f for f in files if keys is None or f.stem in keys]

    def done(self, fingerprint: str, keys: set[str] | None = None) -> set[str]:
        """Keys (of ``keys``, if given) of the rows that ran to the end with code of ``fingerprint``."""
        keep = set()
        for f in self._files(keys):
            t = pq.read_table(f, columns=["key", "fingerprint", "error"])
            if t["fingerprint"][0].as_py() == fingerprint and t["error"][0].as_py() is None:
                keep.add(t["key"][0].as_py())
        return keep

    def write(self, record: dict) -> None:
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        with staged_file(self.rows_dir / f"{record['key']}.parquet") as tmp:
            pq.write_table(pa.Table.from_pylist([record]), tmp)

    def table(self, current: list[Row] | None = None) -> pa.Table:
        """Every stored row (of ``current``, if given, with its index there), sorted by its index."""
        index = {r.key: r.index for r in current} if current is not None else None
        files = self._files(set(index) if index is not None else None)
        if not files:
            return pa.table({})
        t = pa.concat_tables([pq.read_table(f) for f in files], promote_options="permissive")
        if index is not None:
            t = t.set_column(t.column_names.index("index"), "index", pa.array([index[k] for k in t["key"].to_pylist()]))
        return t.sort_by("index")

    def set_aside(self, keys: set[str]) -> tuple[int, Path | None]:
        """Move the rows that are not of ``keys`` (an earlier definition's) to ``aside/<time>/``; how many
        and where."""
        old = [f for f in self._files(None) if f.stem not in keys]
        if not old:
            return 0, None
        aside = self.folder / "aside" / time.strftime("%Y%m%d-%H%M%S")
        aside = aside.with_name(f"{aside.name}-{os.getpid()}") if aside.exists() else aside
        aside.mkdir(parents=True)
        for f in old:
            f.replace(aside / f.name)
        return len(old), aside

    def consolidate(self, table: pa.Table) -> Path:
        """``table.parquet``: ``table`` (every row, :meth:`table`) in one file, written aside and renamed."""
        path = self.folder / "table.parquet"
        with staged_file(path) as tmp:
            pq.write_table(table, tmp)
        return path
