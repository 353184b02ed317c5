"""Terrain as convex prisms: the same description builds the PyBullet world and the planner's height map.

A prism is a convex footprint polygon in the world xy plane, extruded from a
flat bottom up to a (possibly inclined) top plane ``z = a + b x + c y``. Boxes,
ramps and slabs with holes are all prisms, so a course is a list of them over a
flat floor. :class:`HeightMap` rasterises the list to a grid of the highest top
surface, which is all the planner sees (as a robot would see a lidar map).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from base.errors import RoughgenError

Point = tuple[float, float]


class TerrainError(RoughgenError, ValueError):
    """A terrain primitive is malformed (non-convex footprint, top below bottom, ...)."""


@dataclass(frozen=True)
class Prism:
    """A convex footprint (counter-clockwise xy vertices) with top plane ``z = a + b x + c y``."""

    footprint: tuple[Point, ...]
    top: tuple[float, float, float]
    bottom: float
    kind: str = "block"

    def __post_init__(self) -> None:
        pts = np.asarray(self.footprint, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 3 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise TerrainError(f"{self.kind}: footprint needs >= 3 finite (x, y) vertices, got {self.footprint!r}")
        edges = np.roll(pts, -1, axis=0) - pts
        cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        if np.any(cross <= 0):
            raise TerrainError(f"{self.kind}: footprint must be convex and counter-clockwise")
        if np.any(self.height(pts[:, 0], pts[:, 1]) <= self.bottom):
            raise TerrainError(f"{self.kind}: top surface must lie above the bottom z={self.bottom}")

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        a, b, c = self.top
        return a + b * np.asarray(x) + c * np.asarray(y)

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Boolean mask: (x, y) inside the footprint (edges included)."""
        inside = np.ones(np.broadcast(x, y).shape, dtype=bool)
        pts = self.footprint
        for k, (x0, y0) in enumerate(pts):
            x1, y1 = pts[(k + 1) % len(pts)]
            inside &= (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0) >= -1e-12
        return inside

    def vertices(self) -> list[tuple[float, float, float]]:
        """Top and bottom corners (a convex hull for the physics engine)."""
        top = [(x, y, float(self.height(x, y))) for x, y in self.footprint]
        return top + [(x, y, self.bottom) for x, y in self.footprint]


def _rect(cx: float, cy: float, length: float, width: float, yaw: float) -> tuple[Point, ...]:
    c, s = math.cos(yaw), math.sin(yaw)
    corners = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))
    return tuple((cx + c * u * length - s * v * width, cy + s * u * length + c * v * width) for u, v in corners)


def block(
    cx: float,
    cy: float,
    length: float,
    width: float,
    height: float,
    yaw: float = 0.0,
    floor: float = 0.0,
    kind: str = "block",
) -> Prism:
    """A flat-topped box centred at (cx, cy), ``length`` along ``yaw``, top at ``height`` (``kind``:
    "ground" for raised ground the obstacles stand on, which is rendered apart from them)."""
    return Prism(_rect(cx, cy, length, width, yaw), (height, 0.0, 0.0), floor, kind)


def ramp(
    x0: float, y0: float, yaw: float, length: float, width: float, h0: float, h1: float, floor: float = 0.0
) -> Prism:
    """An inclined plane from height ``h0`` at (x0, y0) rising to ``h1`` after ``length`` along ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    g = (h1 - h0) / length
    top = (h0 - g * (c * x0 + s * y0), g * c, g * s)
    return Prism(_rect(x0 + c * length / 2, y0 + s * length / 2, length, width, yaw), top, floor, "ramp")


def slope_ramp(x0: float, y0: float, yaw: float, angle_deg: float, width: float, h0: float, h1: float) -> Prism:
    """A ramp of the given inclination between heights ``h0`` and ``h1`` (up or down along ``yaw``)."""
    length = abs(h1 - h0) / math.tan(math.radians(angle_deg))
    return ramp(x0, y0, yaw, length, width, h0, h1, floor=min(h0, h1) - 0.5)


@dataclass(frozen=True)
class Terrain:
    """A flat floor at ``floor`` plus prisms, and the rectangle the height map covers."""

    prisms: tuple[Prism, ...]
    bounds: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max
    floor: float = 0.0

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Highest surface at (x, y): the floor or the top of a prism."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        z = np.full(x.shape, self.floor)
        for prism in self.prisms:
            inside = prism.contains(x, y)
            z = np.where(inside, np.maximum(z, prism.height(x, y)), z)
        return z

    def height_map(self, res: float = 0.05) -> HeightMap:
        x0, x1, y0, y1 = self.bounds
        xs = np.arange(x0, x1 + res / 2, res)
        ys = np.arange(y0, y1 + res / 2, res)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        return HeightMap(x0, y0, res, self.height(gx, gy), self.floor)


@dataclass(frozen=True)
class HeightMap:
    """Heights on a regular grid: ``z[i, j]`` at ``(x0 + i res, y0 + j res)``; outside it, ``floor``."""

    x0: float
    y0: float
    res: float
    z: np.ndarray
    floor: float = 0.0

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear height at (x, y)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        fi = (x - self.x0) / self.res
        fj = (y - self.y0) / self.res
        n, m = self.z.shape
        inside = (fi >= 0) & (fi <= n - 1) & (fj >= 0) & (fj <= m - 1)
        i = np.clip(np.floor(fi).astype(int), 0, n - 2)
        j = np.clip(np.floor(fj).astype(int), 0, m - 2)
        ti = np.clip(fi - i, 0.0, 1.0)
        tj = np.clip(fj - j, 0.0, 1.0)
        z = (
            self.z[i, j] * (1 - ti) * (1 - tj)
            + self.z[i + 1, j] * ti * (1 - tj)
            + self.z[i, j + 1] * (1 - ti) * tj
            + self.z[i + 1, j + 1] * ti * tj
        )
        return np.where(inside, z, self.floor)

    def closing(self, half_width: float) -> HeightMap:
        """Morphological closing (max then min filter over a square window): fills gaps narrower than
        ``2 half_width`` (a trench a track bridges) and leaves steps and slopes where they are."""
        k = round(half_width / self.res)
        dil = _window_filter(self.z, k, np.maximum, -np.inf)
        return self._with(_window_filter(dil, k, np.minimum, np.inf))

    def cone_envelope(self, slope: float, radius: float) -> HeightMap:
        """Upper envelope ``max_q z(q) - slope |p - q|_inf`` over a square window of half-size ``radius``.

        It is the surface a track of limited inclination drapes over: steps become
        ramps that start before the edge, narrow trenches are bridged. The L-inf
        distance makes the filter separable (two passes of 1-D shifted maxima).
        """
        k = round(radius / self.res)
        return self._with(_window_filter(self.z, k, np.maximum, -np.inf, slope * self.res))

    def _with(self, z: np.ndarray) -> HeightMap:
        return HeightMap(self.x0, self.y0, self.res, z, self.floor)


def _window_filter(z: np.ndarray, k: int, op: Callable[..., np.ndarray], pad: float, drop: float = 0.0) -> np.ndarray:
    """Separable filter over a square window of half-size ``k`` cells, one axis after the other:
    ``op`` of the neighbours ``d`` cells away, each lowered by ``drop * d`` (cells beyond the map
    count as ``pad``)."""
    out = z
    for axis in (0, 1):
        acc = out.copy()
        for d in range(1, k + 1):
            fwd = np.full_like(out, pad)
            bwd = np.full_like(out, pad)
            head = [slice(None)] * 2
            tail = [slice(None)] * 2
            head[axis], tail[axis] = slice(d, None), slice(None, -d)
            fwd[tuple(head)] = out[tuple(tail)]
            bwd[tuple(tail)] = out[tuple(head)]
            acc = op(acc, op(fwd, bwd) - drop * d)
        out = acc
    return out


def slab_with_holes(
    bounds: tuple[float, float, float, float], holes: Sequence[tuple[float, float, float, float]], top: float = 0.0
) -> list[Prism]:
    """Axis-aligned slabs covering ``bounds`` at height ``top`` except the rectangular ``holes``."""
    x0, x1, y0, y1 = bounds
    xs = sorted({x0, x1, *(h[0] for h in holes), *(h[1] for h in holes)})
    ys = sorted({y0, y1, *(h[2] for h in holes), *(h[3] for h in holes)})
    out = []
    cells = list(itertools.pairwise(ys))
    for xa, xb in itertools.pairwise(xs):
        # merge consecutive y cells of a column that are not holes into one slab
        free = [
            not any(h[0] <= (xa + xb) / 2 <= h[1] and h[2] <= (ya + yb) / 2 <= h[3] for h in holes) for ya, yb in cells
        ]
        k = 0
        while k < len(cells):
            if not free[k]:
                k += 1
                continue
            j = k
            while j + 1 < len(cells) and free[j + 1]:
                j += 1
            ya, yb = cells[k][0], cells[j][1]
            out.append(block((xa + xb) / 2, (ya + yb) / 2, xb - xa, yb - ya, top, floor=top - 1.0, kind="ground"))
            k = j + 1
    return out
