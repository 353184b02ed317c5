"""The simulated terrain: prisms refused when malformed, height maps of blocks, ramps and holes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.sixtrack.params import load_params
from sim.terrain import Prism, Terrain, TerrainError, ramp, slab_with_holes

P = load_params()


def test_malformed_prisms_are_refused():
    with pytest.raises(TerrainError, match="convex"):
        Prism(((0, 0), (1, 1), (1, 0), (0, 1)), (1.0, 0.0, 0.0), 0.0)  # self-crossing
    with pytest.raises(TerrainError, match="above the bottom"):
        Prism(((0, 0), (1, 0), (1, 1)), (-1.0, 0.0, 0.0), 0.0)
    with pytest.raises(TerrainError, match="finite"):
        Prism(((0, 0), (1, math.nan), (1, 1)), (1.0, 0.0, 0.0), 0.0)


def test_height_map_of_blocks_ramps_and_holes():
    hole = (2.0, 2.8, -1.0, 1.0)
    terrain = Terrain(
        (*slab_with_holes((-1.0, 6.0, -2.0, 2.0), [hole]), ramp(4.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.5, floor=-0.5)),
        (-1.0, 6.0, -2.0, 2.0),
        floor=-0.4,
    )
    x = np.array([0.0, 2.4, 2.4, 4.5, 5.5])
    y = np.array([0.0, 0.0, 1.5, 0.0, 0.0])
    np.testing.assert_allclose(terrain.height(x, y), [0.0, -0.4, 0.0, 0.25, 0.0], atol=1e-12)
    hm = terrain.height_map(0.05)
    closed = hm.closing(0.5)  # the 0.8 m gap is bridged, the ramp is kept
    assert float(closed.sample(2.4, 0.0)) == pytest.approx(0.0, abs=1e-9)
    assert float(closed.sample(4.5, 0.0)) == pytest.approx(0.25, abs=0.03)
    env = hm.cone_envelope(1.0, 1.0)  # the hole becomes a V no deeper than the slope allows
    assert -0.41 < float(env.sample(2.4, 0.0)) < -0.3
