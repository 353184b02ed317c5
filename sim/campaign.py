"""What every robot's scenario campaign shares: atomic run folders, parallel runs, summaries."""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path


def cell(v: object, digits: int = 3) -> str:
    """A report table cell: '-' for missing, yes/no for flags, ``digits`` decimals for floats."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@contextmanager
def atomic_dir(final: Path) -> Iterator[Path]:
    """A temporary folder beside ``final`` that replaces it only once the block completes."""
    tmp = final.with_name(f".{final.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)


def run_pairs(
    fn: Callable[[str, str], dict],
    pairs: list[tuple[str, str]],
    jobs: int,
    cost: Callable[[str, str], float] | None = None,
) -> dict[str, dict[str, dict]]:
    """``fn(scenario, variant)`` for every pair, in ``jobs`` processes; results by scenario and variant.

    With ``cost`` (a guess at a run's length), the longest runs start first, so that no long one is
    left to run alone at the end while the other workers idle.
    """
    if cost is not None:
        pairs = sorted(pairs, key=lambda sv: -cost(*sv))
    results: dict[str, dict[str, dict]] = {}
    if jobs <= 1:
        for s, v in pairs:
            results.setdefault(s, {})[v] = fn(s, v)
        return results
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(fn, s, v): (s, v) for s, v in pairs}
        for fut in as_completed(futures):
            s, v = futures[fut]
            results.setdefault(s, {})[v] = fut.result()
    return results


def merge_summary(folder: Path, runs: dict[str, dict]) -> dict[str, dict]:
    """Add ``runs`` to ``folder/summary.json`` (runs of other variants stay) and return the whole."""
    summary = folder / "summary.json"
    merged = json.loads(summary.read_text()) if summary.is_file() else {}
    merged.update(runs)
    folder.mkdir(parents=True, exist_ok=True)
    summary.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    return merged
