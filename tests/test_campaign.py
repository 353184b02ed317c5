"""Helpers the three robots' simulations share: the campaign runner and the contact models' cross product."""

from __future__ import annotations

import numpy as np

from sim.campaign import run_pairs
from sim.world import cross


def _echo(scenario: str, variant: str) -> dict:
    return {"run": f"{scenario}/{variant}"}


def test_longest_runs_start_first_and_results_keep_their_keys():
    calls: list[str] = []

    def fn(s: str, v: str) -> dict:
        calls.append(f"{s}/{v}")
        return _echo(s, v)

    pairs = [("a", "x"), ("a", "y"), ("b", "x"), ("c", "x")]
    length = {"a": 1.0, "b": 3.0, "c": 2.0}
    results = run_pairs(fn, pairs, jobs=1, cost=lambda s, _v: length[s])
    assert calls == ["b/x", "c/x", "a/x", "a/y"]  # by cost, and in the given order among equals
    assert results == {
        "a": {"x": {"run": "a/x"}, "y": {"run": "a/y"}},
        "b": {"x": {"run": "b/x"}},
        "c": {"x": {"run": "c/x"}},
    }
    assert run_pairs(_echo, pairs, jobs=2, cost=lambda s, _v: length[s]) == results  # in worker processes


def test_cross_gives_np_cross_bit_for_bit():
    rng = np.random.default_rng(7)
    for _ in range(200):
        scale = 10.0 ** rng.uniform(-6, 6)
        n = int(rng.integers(1, 20))
        for a, b in (
            (rng.normal(size=3) * scale, rng.normal(size=3)),
            (rng.normal(size=(n, 3)) * scale, rng.normal(size=(n, 3))),
            (rng.normal(size=3), rng.normal(size=(n, 3)) * scale),
            (rng.normal(size=(n, 3)), rng.normal(size=3) * scale),
        ):
            assert np.array_equal(cross(a, b), np.cross(a, b))
    assert cross([0, 0, 2], [1, 2, 3]).dtype == np.float64
