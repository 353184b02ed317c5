"""The route: waypoints rounded at their corners, low-passed along their length, resampled evenly."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


def smooth_route(waypoints: np.ndarray, ds: float, corner: float = 1.0, smooth: float = 0.0) -> np.ndarray:
    """A route through the waypoints sampled every ``ds``: straight segments joined by quadratic
    Beziers ``corner`` long on each side of a waypoint, then low-passed along its length (a Gaussian
    of ``smooth`` metres), so that the heading has no kinks where the Beziers meet the segments or
    where closely spaced waypoints meet each other."""
    w = np.asarray(waypoints, dtype=float)
    pts = [w[0]]
    for k in range(1, len(w) - 1):
        a, b, c = w[k - 1], w[k], w[k + 1]
        da = min(corner, float(np.linalg.norm(b - a)) / 2)
        dc = min(corner, float(np.linalg.norm(c - b)) / 2)
        p0 = b + (a - b) / np.linalg.norm(a - b) * da
        p2 = b + (c - b) / np.linalg.norm(c - b) * dc
        for t in np.linspace(0, 1, max(25, int(np.ceil(4 * (da + dc) / ds)))):
            pts.append((1 - t) ** 2 * p0 + 2 * (1 - t) * t * b + t**2 * p2)
    pts.append(w[-1])
    route = _resample(np.array(pts), ds)
    if smooth > 0 and len(route) > 2:
        # the ends are extended along their own directions first, so the low-pass keeps them in place
        pad = int(np.ceil(4 * smooth / ds))
        steps = np.arange(1, pad + 1)[:, None] * ds
        head = route[0] - steps[::-1] * _unit(route[1] - route[0])
        tail = route[-1] + steps * _unit(route[-1] - route[-2])
        padded = gaussian_filter1d(np.vstack([head, route, tail]), smooth / ds, axis=0, mode="nearest")
        route = _resample(padded[pad:-pad], ds)
    return route


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _resample(points: np.ndarray, ds: float) -> np.ndarray:
    """``points`` (a polyline) resampled every ``ds`` along its length."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arr = points[np.concatenate([[True], seg > 1e-9])]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(arr, axis=0), axis=1))])
    grid = np.arange(0.0, s[-1], ds)
    return np.column_stack([np.interp(grid, s, arr[:, 0]), np.interp(grid, s, arr[:, 1])])
