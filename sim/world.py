"""A headless PyBullet world built from a :class:`~sim.terrain.Terrain`, and snapshots of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
from numpy.typing import ArrayLike

from sim.terrain import Terrain

GROUND_FRICTION = 0.9
#: rendered colours of the terrain's prisms by kind: raised ground (a slab with holes cut in it) pale,
#: so the obstacles on it stand out
PRISM_COLOUR = {
    "ground": [0.72, 0.72, 0.68, 1],
    "block": [0.55, 0.45, 0.35, 1],
    "ramp": [0.45, 0.55, 0.40, 1],
}
#: the software renderer's light: fixed in the world, from high up and off the vertical, so faces
#: that meet at an edge (a step's top and its face) shade differently
LIGHT = {
    "lightDirection": [-1.0, -2.0, 4.0],
    "lightAmbientCoeff": 0.55,
    "lightDiffuseCoeff": 0.55,
    "lightSpecularCoeff": 0.05,
}


def cross(u: ArrayLike, v: ArrayLike) -> np.ndarray:
    """Cross product of 3-vectors, or row-wise of (n, 3) arrays (either side may be one 3-vector).

    The same products and differences as ``np.cross``, so the same bits, without its axis handling,
    which costs tens of microseconds a call: the per-contact force models call it every physics step.
    """
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    if u.ndim == 1 and v.ndim == 1:  # in Python floats: the same double arithmetic, a fraction of the calls
        a0, a1, a2 = u.tolist()
        b0, b1, b2 = v.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    out = np.empty(u.shape if u.ndim >= v.ndim else v.shape)
    out[..., 0] = u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1]
    out[..., 1] = u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2]
    out[..., 2] = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return out


class World:
    """One DIRECT physics client with the terrain loaded; ``close()`` (or ``with``) releases it."""

    def __init__(self, terrain: Terrain, dt: float, gravity: float = 9.81) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.dt = dt
        self.terrain = terrain
        cid = self.client
        pb.setGravity(0, 0, -gravity, physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=dt, numSolverIterations=60, enableConeFriction=1, physicsClientId=cid
        )
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        self.ground = [pb.createMultiBody(0, plane, basePosition=[0, 0, terrain.floor], physicsClientId=cid)]
        for prism in terrain.prisms:
            verts = prism.vertices()
            col = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, physicsClientId=cid)
            vis = pb.createVisualShape(
                pb.GEOM_MESH,
                vertices=verts,
                indices=_hull_indices(len(prism.footprint)),
                rgbaColor=PRISM_COLOUR.get(prism.kind, PRISM_COLOUR["block"]),
                physicsClientId=cid,
            )
            self.ground.append(pb.createMultiBody(0, col, vis, physicsClientId=cid))
        for body in self.ground:
            pb.changeDynamics(body, -1, lateralFriction=GROUND_FRICTION, physicsClientId=cid)

    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)

    def snapshot(self, target: np.ndarray, yaw_deg: float, path: Path, size: tuple[int, int] = (480, 320)) -> None:
        """Render a view of ``target`` with the software renderer (works without a display) to PNG."""
        import matplotlib.image as mpimg

        view = pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[float(v) for v in target],
            distance=5.5,
            yaw=yaw_deg,
            pitch=-25,
            roll=0,
            upAxisIndex=2,
            physicsClientId=self.client,
        )
        proj = pb.computeProjectionMatrixFOV(fov=50, aspect=size[0] / size[1], nearVal=0.1, farVal=60)
        _, _, rgba, _, _ = pb.getCameraImage(
            size[0], size[1], view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=self.client, **LIGHT
        )
        img = np.reshape(np.asarray(rgba, dtype=np.uint8), (size[1], size[0], 4))[:, :, :3]
        path.parent.mkdir(parents=True, exist_ok=True)
        mpimg.imsave(path, img)

    def close(self) -> None:
        if self.client >= 0:
            pb.disconnect(self.client)
            self.client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _hull_indices(n: int) -> list[int]:
    """Triangles of a prism with ``n`` top vertices (0..n-1) over ``n`` bottom ones (n..2n-1)."""
    tri = []
    for k in range(1, n - 1):
        tri += [0, k, k + 1]
        tri += [n, n + k + 1, n + k]
    for k in range(n):
        a, b = k, (k + 1) % n
        tri += [a, n + a, n + b, a, n + b, b]
    return tri
