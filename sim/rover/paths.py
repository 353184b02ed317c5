"""Reference paths: sampled points with heading, curvature and curvilinear abscissa, and projection."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from base.errors import RoughgenError


class PathError(RoughgenError, ValueError):
    """A path that cannot be built (empty, non-finite, a segment of no length)."""


@dataclass(frozen=True)
class Path:
    """Points every ``ds`` metres: position, tangent heading and curvature (left turns positive)."""

    xy: np.ndarray  # (n, 2)
    psi: np.ndarray  # (n,)
    c: np.ndarray  # (n,)
    ds: float

    @property
    def s(self) -> np.ndarray:
        return np.arange(len(self.xy)) * self.ds

    @property
    def length(self) -> float:
        return float((len(self.xy) - 1) * self.ds)

    @classmethod
    def from_segments(
        cls, segments: list[tuple[float, float]], start: tuple[float, float, float] = (0.0, 0.0, 0.0), ds: float = 0.02
    ) -> Path:
        """Chain of constant-curvature pieces ``(length, curvature)`` from ``start = (x, y, heading)``."""
        if not segments:
            raise PathError("a path needs at least one segment")
        cs: list[float] = []
        for length, curv in segments:
            if not (np.isfinite(length) and np.isfinite(curv)) or length <= 0:
                raise PathError(f"segment (length {length}, curvature {curv}) needs a finite length > 0")
            cs += [curv] * max(1, round(length / ds))
        return cls.from_curvature(np.array(cs), start, ds)

    @classmethod
    def from_curvature(
        cls, curvature: np.ndarray, start: tuple[float, float, float] = (0.0, 0.0, 0.0), ds: float = 0.02
    ) -> Path:
        """The path whose curvature over each ``ds`` step is ``curvature[k]`` (exact arcs per step)."""
        c = np.asarray(curvature, dtype=float)
        if c.ndim != 1 or c.size == 0 or not np.all(np.isfinite(c)):
            raise PathError("curvature must be a non-empty 1-D array of finite numbers")
        xs, ys, ps = [start[0]], [start[1]], [start[2]]
        for curv in c:
            psi0 = ps[-1]
            psi1 = psi0 + curv * ds
            if abs(curv) > 1e-12:
                dx, dy = (np.sin(psi1) - np.sin(psi0)) / curv, (np.cos(psi0) - np.cos(psi1)) / curv
            else:
                dx, dy = ds * np.cos(psi0), ds * np.sin(psi0)
            xs.append(xs[-1] + dx)
            ys.append(ys[-1] + dy)
            ps.append(psi1)
        return cls(np.column_stack([xs, ys]), np.array(ps), np.append(c, c[-1]), ds)

    def since_change(self) -> np.ndarray:
        """Per point: the distance travelled since the curvature last changed [m]."""
        change = np.concatenate([[True], np.abs(np.diff(self.c)) > 1e-9])
        last = np.maximum.accumulate(np.where(change, np.arange(len(self.c)), 0))
        return (np.arange(len(self.c)) - last) * self.ds

    def index(self, s: float) -> int:
        return int(np.clip(round(s / self.ds), 0, len(self.xy) - 1))

    def curvature(self, s: float) -> float:
        return float(self.c[self.index(s)])

    def sharpest(self, s: float, distance: float) -> float:
        """The curvature of largest magnitude (signed) over ``[s, s + distance]``."""
        window = self.c[self.index(s) : self.index(s + distance) + 1]
        return float(window[np.argmax(np.abs(window))]) if window.size else 0.0

    def project(
        self, p: np.ndarray, s_hint: float, back: float = 2.0, ahead: float = 6.0
    ) -> tuple[float, float, float]:
        """``(s, y, psi_r)`` of the closest path point to ``p`` near ``s_hint`` (a path may cross itself).

        ``y`` is positive when ``p`` is left of the path.
        """
        lo, hi = self.index(s_hint - back), self.index(s_hint + ahead)
        seg = self.xy[lo : hi + 1]
        k = lo + int(np.argmin(np.sum((seg - p) ** 2, axis=1)))
        # refine on the neighbouring segment
        k0 = max(0, min(k, len(self.xy) - 2))
        a, b = self.xy[k0], self.xy[k0 + 1]
        t = float(np.clip((p - a) @ (b - a) / (self.ds**2), -1.0, 2.0))
        if t < 0 and k0 > 0:
            k0 -= 1
            a, b = self.xy[k0], self.xy[k0 + 1]
            t = float(np.clip((p - a) @ (b - a) / (self.ds**2), 0.0, 1.0))
        s = (k0 + t) * self.ds
        psi = float(self.psi[k0] + t * (self.psi[k0 + 1] - self.psi[k0]))
        tangent = np.array([np.cos(psi), np.sin(psi)])
        d = p - (a + t * (b - a))
        return float(s), float(tangent[0] * d[1] - tangent[1] * d[0]), psi


def two_circles(radius: float = 5.0, straight: float = 10.0) -> Path:
    """A straight, a full circle to the right, a straight, a full circle to the left, a straight.

    Like the paper's test path: the first circle lies on asphalt, the second on grass (see
    :func:`sim.rover.scenarios.circles_ground`). Both circles return to the x axis, where the path goes on.
    """
    loop = 2 * np.pi * radius
    return Path.from_segments(
        [(straight, 0.0), (loop, -1.0 / radius), (straight, 0.0), (loop, 1.0 / radius), (straight, 0.0)]
    )
