"""Traversability: the height map in PyBullet, bank angles, the planner's speed profiles and its pick."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from models.rover.params import G, load_params
from sim.rover import traversability as tv
from sim.rover.paths import Path

P = load_params()


def test_heightfield_in_pybullet_matches_the_grid():
    grid = tv.hill_grid()
    cid = pb.connect(pb.DIRECT)
    try:
        grid.add_to(cid)
        rng = np.random.default_rng(0)
        for x, y in rng.uniform([-5, -20], [55, 20], (25, 2)):
            hit = pb.rayTest([x, y, 10.0], [x, y, -10.0], physicsClientId=cid)[0]
            assert hit[3][2] == pytest.approx(float(grid.height(x, y)), abs=0.01)
    finally:
        pb.disconnect(cid)


def test_bank_of_a_plane_tilted_across_the_path():
    """A plane rising to the left by 0.2 per metre: bank atan(0.2) along a straight path on the x axis."""
    xs, ys = np.arange(-5, 30, 0.25), np.arange(-10, 10, 0.25)
    grid = tv.HeightGrid(float(xs[0]), float(ys[0]), 0.25, 0.2 * ys[None, :] + 0 * xs[:, None])
    path = Path.from_segments([(20.0, 0.0)])
    np.testing.assert_allclose(tv.bank(path, grid, P), np.arctan(0.2), atol=1e-9)
    pred = tv.predict(path, grid, P, 3.0, 0.3, 2.0)
    assert pred.max_abs_llt == pytest.approx(tv.llt_per_accel(P) * G * 0.2, rel=1e-9)


def test_planner_limits_speed_in_curves_and_picks_the_fastest_safe_path():
    grid = tv.hill_grid()
    plans = {n: tv.predict(p, grid, P, tv.V_DES, tv.LLT_LIMIT, P.brake_decel) for n, p in tv.candidates().items()}
    assert not plans["straight"].safe  # the hill's flank alone exceeds the limit
    assert plans["tight"].safe and plans["wide"].safe
    assert plans["tight"].max_abs_llt == pytest.approx(tv.LLT_LIMIT, abs=1e-6)  # slowed down to the limit
    assert np.min(plans["tight"].v[50:]) < 0.8 * tv.V_DES
    assert plans["straight"].time_s < plans["wide"].time_s < plans["tight"].time_s
