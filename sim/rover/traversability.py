"""Traversability: candidate paths over a height map, the speed the LLT limit allows on each, the pick.

The height map is a regular grid (what a lidar gives once gridded). Along a path the roll/LLT model
sees two things: the curvature (lateral acceleration ``v^2 c``) and the ground's bank across the
track, read from the map under the left and right wheels over the wheelbase. In a steady state the
lateral load transfer is ``k (v^2 c + g tan(bank))`` with ``k`` the model's LLT per unit lateral
acceleration (roll of the suspension plus the direct moment of the lateral force, see
:attr:`models.rover.params.RoverParams.llt_per_roll`). The highest speed keeping ``|LLT| <= limit``
follows at every point; forward and backward passes with the drive's acceleration and braking make it
a speed profile, and its integral the predicted time. A path where the bank alone exceeds the limit
is unsafe at any speed. The planner picks the fastest safe path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from models.rover.params import G, RoverParams
from sim.rover.paths import Path


@dataclass(frozen=True)
class HeightGrid:
    """Heights ``z[i, j]`` at ``(x0 + i dx, y0 + j dx)``."""

    x0: float
    y0: float
    dx: float
    z: np.ndarray

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Bilinear interpolation, clamped to the grid."""
        fx = np.clip((np.asarray(x) - self.x0) / self.dx, 0, self.z.shape[0] - 1.000001)
        fy = np.clip((np.asarray(y) - self.y0) / self.dx, 0, self.z.shape[1] - 1.000001)
        i, j = np.floor(fx).astype(int), np.floor(fy).astype(int)
        tx, ty = fx - i, fy - j
        z = self.z
        return (
            z[i, j] * (1 - tx) * (1 - ty)
            + z[i + 1, j] * tx * (1 - ty)
            + z[i, j + 1] * (1 - tx) * ty
            + z[i + 1, j + 1] * tx * ty
        )

    def add_to(self, client: int) -> int:
        """The grid as a PyBullet heightfield (its data runs along x first; it is centred on its base)."""
        nx, ny = self.z.shape
        shape = pb.createCollisionShape(
            pb.GEOM_HEIGHTFIELD,
            meshScale=[self.dx, self.dx, 1.0],
            heightfieldData=self.z.T.ravel().tolist(),
            numHeightfieldRows=nx,
            numHeightfieldColumns=ny,
            physicsClientId=client,
        )
        body = pb.createMultiBody(0, shape, physicsClientId=client)
        centre = [self.x0 + (nx - 1) * self.dx / 2, self.y0 + (ny - 1) * self.dx / 2, (self.z.max() + self.z.min()) / 2]
        pb.resetBasePositionAndOrientation(body, centre, [0, 0, 0, 1], physicsClientId=client)
        pb.changeVisualShape(body, -1, rgbaColor=[0.45, 0.45, 0.4, 1], physicsClientId=client)
        return body


def bank(path: Path, grid: HeightGrid, p: RoverParams) -> np.ndarray:
    """Bank angle along the path [rad], positive when the right wheels are lower (the robot leans right)."""
    left = np.column_stack([-np.sin(path.psi), np.cos(path.psi)]) * (p.d / 2)
    rows = []
    for back in np.linspace(-p.b, p.a, 5):  # average over the wheelbase
        centre = path.xy + back * np.column_stack([np.cos(path.psi), np.sin(path.psi)])
        zl = grid.height((centre + left)[:, 0], (centre + left)[:, 1])
        zr = grid.height((centre - left)[:, 0], (centre - left)[:, 1])
        rows.append(np.arctan2(zl - zr, p.d))
    return np.mean(rows, axis=0)


def llt_per_accel(p: RoverParams) -> float:
    """Steady-state LLT per m/s^2 of lateral acceleration (the model's)."""
    return p.llt_per_roll * p.m_s * p.h / (p.kr - p.m_s * G * p.h)


@dataclass(frozen=True)
class Prediction:
    v: np.ndarray  # speed profile along the path [m/s]
    time_s: float
    max_abs_llt: float  # predicted along the profile
    safe: bool


def predict(path: Path, grid: HeightGrid, p: RoverParams, v_des: float, limit: float, accel: float) -> Prediction:
    """The fastest speed profile whose steady LLT stays within ``limit``, and its time."""
    k = llt_per_accel(p)
    tilt = G * np.tan(bank(path, grid, p))
    c = path.c
    # |k (v^2 c + tilt)| <= limit: v^2 c in [-limit/k - tilt, limit/k - tilt]
    hi, lo = limit / k - tilt, -limit / k - tilt
    safe_static = bool(np.all((lo <= 0.0) & (hi >= 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        v2 = np.where(c > 1e-9, hi / c, np.where(c < -1e-9, lo / c, np.inf))
    v = np.minimum(np.sqrt(np.clip(v2, 0.0, None)), v_des)
    v = np.maximum(v, 0.3)  # the robot still creeps where the limit is reached at rest
    v[0] = 0.0  # it starts at rest
    ds = path.ds
    for i in range(1, len(v)):  # acceleration
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2 * accel * ds))
    for i in range(len(v) - 2, -1, -1):  # braking
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * p.brake_decel * ds))
    llt = k * (v**2 * c + tilt)
    time = float(np.sum(ds / np.maximum(0.5 * (v[1:] + v[:-1]), 1e-3)))
    return Prediction(v, time, float(np.max(np.abs(llt))), safe_static and bool(np.max(np.abs(llt)) <= limit + 1e-9))


def hill_grid() -> HeightGrid:
    """A field with a long hill beside the straight line from start to goal and low bumps."""
    dx = 0.25
    xs = np.arange(-10.0, 60.0 + dx, dx)
    ys = np.arange(-25.0, 25.0 + dx, dx)
    x, y = np.meshgrid(xs, ys, indexing="ij")
    hill = 2.2 * np.exp(-(((x - 25.0) / 9.0) ** 2) - ((y - 6.0) / 5.0) ** 2)
    bumps = 0.04 * np.sin(0.9 * x) * np.cos(0.7 * y)
    return HeightGrid(float(xs[0]), float(ys[0]), dx, hill + bumps)


def candidates(goal: float = 50.0, offset: float = 5.0) -> dict[str, Path]:
    """From (0, 0) to (goal, 0): straight along the hill's flank, a tight detour and a wide one.

    A detour is an S-bend out to ``y = -offset``, a straight, and the mirror S-bend back. Each S-bend
    has a sinusoidal curvature (continuous: no step in the steering or the roll), ``-A sin(2 pi s / L)``
    over its length ``L``; ``A`` is set so the bend shifts the path by ``offset``.
    """
    ds = 0.02

    def detour(bend: float) -> Path:
        s = np.arange(0.0, bend, ds)
        shape = np.sin(2 * np.pi * s / bend)
        # lateral shift per unit amplitude, then the amplitude that gives the offset (two passes:
        # the shift is slightly non-linear in the amplitude)
        amp = 2 * np.pi * offset / bend**2
        for _ in range(3):
            out = Path.from_curvature(-amp * shape, ds=ds)
            amp *= offset / -out.xy[-1, 1]
        s_bend = Path.from_curvature(-amp * shape, ds=ds)
        flat = goal - 2 * float(s_bend.xy[-1, 0])
        curv = np.concatenate([-amp * shape, np.zeros(round(flat / ds)), amp * shape])
        return Path.from_curvature(curv, ds=ds)

    return {"straight": Path.from_segments([(goal, 0.0)]), "tight": detour(11.0), "wide": detour(24.0)}


V_DES = 3.5
LLT_LIMIT = 0.3
