"""The simulated six-track robot: passive sprung cantilevers, velocity-driven flippers, belt traction.

Tracks. PyBullet resolves the contacts of each track's belt contour (the
overlapping wheel cylinders of the simulation URDF) with the terrain, but its
own friction is switched off on the tracks: PyBullet's cone friction
mis-resolves rolling and skidding wheel contacts (a skid-steered vehicle drifts
and will not turn; bullet3 issues #1473 and #2851). Instead, every physics step,
each contact gets a friction force from a belt model: the belt surface moves
around the contour at the belt speed, the slip is the velocity of the belt
surface over the ground, and the force opposes the slip inside an elliptic
friction cone ``(F_long / mu_long)^2 + (F_lat / mu_lat)^2 <= N^2`` with a
regularised Coulomb law (``|F| -> mu N`` once the slip exceeds ``slip_reg``).
The normal force ``N`` is PyBullet's contact force. So the tracks get
traction wherever they touch, skid when they turn, and the slip is an output.
:func:`belt_forces` states the model in numpy; the simulation runs it compiled
(``belt.c``, the same operations in the same order, so the same bits), since it
runs at every physics step and numpy's per-call cost on a few dozen contacts
was a third of a run's time.

Suspension. The cantilever joints carry no motor: a spring and a damper act on
them every physics step, so they deflect under load; their angles and rates
are what the controller receives as the passive joint state.
"""

from __future__ import annotations

import ctypes
import functools
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from base import paths
from codegen.targets.host.build import build_shared
from models.sixtrack.params import N_LEGS, SixTrackParams
from sim.sixtrack.urdf import write_urdf
from sim.world import cross

HERE = Path(__file__).resolve().parent


def _row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1, keepdims=True)`` by the same arithmetic, without its argument handling
    (three calls per physics step)."""
    return np.sqrt(np.add.reduce(x * x, axis=1, keepdims=True))


@dataclass(frozen=True)
class Actuation:
    """Motor, belt and suspension constants of the simulated machine.

    The belt speed and flipper rate limits and the belt's lag default to the model's own (``[limits]``
    and ``[slip]`` in ``params.toml``, see :meth:`for_model`): every controller drives the same
    motors, and the generated controller plans within the limits the machine really has.
    """

    spring_nm_per_rad: float = 6000.0
    damper_nms_per_rad: float = 500.0
    flipper_torque_nm: float = 6000.0
    track_speed_max: float = 1.0  # belt speed limit [m/s]
    flipper_rate_max: float = 1.0  # [rad/s]
    belt_lag_s: float = 0.1  # first-order lag of the belt speed behind its command
    mu_long: float = 1.0  # friction along the belt
    mu_lat: float = 0.6  # friction across the belt (lateral resistance)
    slip_reg: float = 0.05  # slip speed at which the friction saturates [m/s]

    @classmethod
    def for_model(cls, p: SixTrackParams) -> Actuation:
        """The machine with the model's belt speed and flipper rate limits and belt lag."""
        return cls(track_speed_max=p.v_track_max, flipper_rate_max=p.flipper_rate_max, belt_lag_s=p.belt_lag)

    def belt_after(self, belt: np.ndarray, command: np.ndarray, dt: float) -> np.ndarray:
        """The belt speeds ``dt`` later, following ``command`` with the drive's first-order lag."""
        return belt + (command - belt) * min(1.0, dt / self.belt_lag_s)


@dataclass
class State:
    """What the robot's sensors report (localisation, IMU, joint encoders, suspension sensors)."""

    t: float
    pos: np.ndarray  # CoM, world [m]
    rpy: np.ndarray  # roll, pitch, yaw (R = Rz Ry Rx)
    vel: np.ndarray  # CoM velocity, world [m/s]
    omega_body: np.ndarray  # body angular velocity in the body frame [rad/s]
    theta: np.ndarray  # [th11, th12, ..., th61, th62]
    dtheta: np.ndarray  # joint rates, same order
    ends: np.ndarray  # (6, 3) true end points, world
    belt: np.ndarray  # (2,) belt speeds [right, left] [m/s]
    slip: np.ndarray  # (6, 2) belt slip over the ground per track, (along, across) the belt [m/s]; 0 if airborne
    scrub: np.ndarray  # (6,) the part of the slip along the belt from the flipper's own rotation [m/s]
    load: np.ndarray  # (6,) normal force of the ground on each track [N]; 0 if airborne


#: Columns of a contact row: track (0..5), normal force [N], point and contact normal (ground to
#: track, any length) in the world, the track link's rotation (3 x 3 row-major) and origin.
ROW: dict[str, int | slice] = {
    "track": 0,
    "n_force": 1,
    "pt": slice(2, 5),
    "normal": slice(5, 8),
    "rot": slice(8, 17),
    "origin": slice(17, 20),
}
ROW_WIDTH = 20

BeltModel = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray, Actuation, float],
    tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
]


def belt_forces(
    rows: np.ndarray, body: np.ndarray, belt: np.ndarray, flip_rate: np.ndarray, a: Actuation, weight: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The belt model over the contacts (vectorised): per contact its friction force, per track its
    normal load, load-weighted slip (along, across the belt) and load-weighted scrub: the part of the
    slip along the belt that the flipper's own rotation causes, moving the contact about the joint.

    ``rows`` holds one contact per row (columns: :data:`ROW`), ``body`` the body's position, velocity
    and angular velocity (3 x 3, world), ``belt`` the belt speeds (right, left), ``flip_rate`` the
    flipper rate commands. This is the model's specification; the simulation runs the same
    arithmetic compiled (``belt.c``, :func:`belt_kernel`).
    """
    idx = rows[:, ROW["track"]].astype(int)
    pt = rows[:, ROW["pt"]]
    n = rows[:, ROW["normal"]] / _row_norms(rows[:, ROW["normal"]])  # ground -> track
    # an impact can report a normal force many times the machine's weight for one step; a belt
    # cannot grip with more than the whole weight, so each track's friction uses at most that
    per_track = np.bincount(idx, weights=rows[:, ROW["n_force"]], minlength=N_LEGS)
    n_force = rows[:, ROW["n_force"]] * np.minimum(1.0, weight / np.maximum(per_track, 1e-9))[idx]
    rot = rows[:, ROW["rot"]].reshape(-1, 3, 3)
    x_t, y_t = rot[:, :, 0], rot[:, :, 1]
    v_belt = np.where(idx % 2 == 0, belt[1], belt[0])
    base_pos, base_v, base_w = body

    def dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", u, v)[:, None]

    m = -n - dot(-n, y_t) * y_t  # outward normal of the belt contour at the contact
    m /= np.maximum(_row_norms(m), 1e-9)
    belt_dir = cross(y_t, m)  # belt surface motion per unit belt speed
    v_pt = base_v + cross(base_w, pt - base_pos)
    v_flip = flip_rate[idx][:, None] * cross(y_t, pt - rows[:, ROW["origin"]])
    v_pt += v_flip
    slip = v_pt + v_belt[:, None] * belt_dir
    slip -= dot(slip, n) * n
    e_long = x_t - dot(x_t, n) * n
    e_long /= np.maximum(_row_norms(e_long), 1e-9)
    e_lat = cross(n, e_long)
    s_long, s_lat = dot(slip, e_long), dot(slip, e_lat)
    # elliptic cone (F_long/mu_long)^2 + (F_lat/mu_lat)^2 <= N^2, saturating smoothly with the slip
    u_long, u_lat = s_long / a.mu_long, s_lat / a.mu_lat
    gain = n_force[:, None] / np.sqrt(u_long**2 + u_lat**2 + (a.slip_reg / a.mu_long) ** 2)
    force = -gain * (a.mu_long * u_long * e_long + a.mu_lat * u_lat * e_lat)
    load = np.bincount(idx, weights=n_force, minlength=N_LEGS)
    den = np.maximum(load, 1e-9)
    track_slip = np.stack(
        [np.bincount(idx, weights=n_force * comp, minlength=N_LEGS) / den for comp in (s_long[:, 0], s_lat[:, 0])],
        axis=1,
    )
    scrub = np.bincount(idx, weights=n_force * dot(v_flip, e_long)[:, 0], minlength=N_LEGS) / den
    return force, load, track_slip, scrub


@functools.cache
def belt_kernel() -> BeltModel:
    """:func:`belt_forces` compiled from ``belt.c`` (built into ``build/sim/`` once, loaded once per process)."""

    lib = ctypes.CDLL(str(build_shared([HERE / "belt.c"], paths.build_dir() / "sim" / "libsixtrack_belt.so")))
    fn = lib.sixtrack_belt_forces
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]

    def run(
        rows: np.ndarray, body: np.ndarray, belt: np.ndarray, flip_rate: np.ndarray, a: Actuation, weight: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        rows = np.ascontiguousarray(rows, dtype=float)
        n = rows.shape[0]
        if rows.ndim != 2 or rows.shape[1] != ROW_WIDTH:
            raise ValueError(f"belt kernel: contact rows of shape {rows.shape}, not (n, {ROW_WIDTH})")
        state = np.concatenate(
            [
                np.ravel(body),
                np.ravel(belt),
                np.ravel(flip_rate),
                [weight, a.mu_long, a.mu_lat, (a.slip_reg / a.mu_long) ** 2],
            ],
            dtype=float,
        )
        if state.shape != (21,):
            raise ValueError(f"belt kernel: {state.size} numbers of body, belt and flipper state, not 21")
        out = np.empty(3 * n + 4 * N_LEGS)
        if fn(n, rows.ctypes.data, state.ctypes.data, out.ctypes.data) != 0:
            raise ValueError(f"belt kernel: track index outside 0..{N_LEGS - 1}")
        tracks = out[3 * n :]
        return (
            out[: 3 * n].reshape(n, 3),
            tracks[:N_LEGS],
            tracks[N_LEGS : 3 * N_LEGS].reshape(N_LEGS, 2),
            tracks[3 * N_LEGS :],
        )

    return run


class SixTrackSim:
    """Load the robot into ``client`` at ``pos`` with heading ``yaw`` and joint angles ``theta0``."""

    def __init__(
        self,
        client: int,
        p: SixTrackParams,
        pos: tuple[float, float, float],
        yaw: float,
        theta0: np.ndarray,
        act: Actuation | None = None,
        extra_mass_kg: float = 0.0,
    ) -> None:
        self.client = client
        self.p = p
        self.act = act or Actuation.for_model(p)
        with tempfile.TemporaryDirectory() as tmp:
            urdf = write_urdf(Path(tmp) / "sixtrack_sim.urdf", p, wheels=True)
            quat = pb.getQuaternionFromEuler([0, 0, yaw])
            self.body = pb.loadURDF(str(urdf), pos, quat, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        self.joint = {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=client)):
            self.joint[pb.getJointInfo(self.body, j, physicsClientId=client)[1].decode()] = j
        self.cant = [self.joint[f"cantilever_joint_{i + 1}"] for i in range(N_LEGS)]
        self.flip = [self.joint[f"flipper_joint_{i + 1}"] for i in range(N_LEGS)]
        self.ends = [self.joint[f"end_joint_{i + 1}"] for i in range(N_LEGS)]
        self.track_of_link = {j: i for i, j in enumerate(self.flip)}
        self.theta_rest = np.asarray(theta0[0::2], dtype=float).copy()
        for i in range(N_LEGS):
            pb.resetJointState(self.body, self.cant[i], float(theta0[2 * i]), physicsClientId=client)
            pb.resetJointState(self.body, self.flip[i], float(theta0[2 * i + 1]), physicsClientId=client)
            pb.changeDynamics(self.body, self.flip[i], lateralFriction=0.0, physicsClientId=client)
        pb.setJointMotorControlArray(
            self.body, self.cant, pb.VELOCITY_CONTROL, forces=[0.0] * N_LEGS, physicsClientId=client
        )
        if extra_mass_kg:
            m = pb.getDynamicsInfo(self.body, -1, physicsClientId=client)[0]
            pb.changeDynamics(self.body, -1, mass=m + extra_mass_kg, physicsClientId=client)
        mass = sum(
            pb.getDynamicsInfo(self.body, j, physicsClientId=client)[0]
            for j in range(-1, pb.getNumJoints(self.body, physicsClientId=client))
        )
        self.weight = 9.81 * mass
        self.belt = np.zeros(2)  # actual belt speeds (right, left)
        self.belt_cmd = np.zeros(2)
        self.slip = np.zeros((N_LEGS, 2))
        self.scrub = np.zeros(N_LEGS)
        self.load = np.zeros(N_LEGS)
        self.flip_cmd = np.zeros(N_LEGS)
        self.command(0.0, 0.0, np.zeros(N_LEGS))

    def command(self, vr: float, vl: float, flipper_rates: np.ndarray) -> None:
        """Belt speed commands of the right and left tracks [m/s] and flipper rates [rad/s], saturated."""
        a = self.act
        self.belt_cmd = np.clip([vr, vl], -a.track_speed_max, a.track_speed_max)
        self.flip_cmd = np.clip(np.asarray(flipper_rates, dtype=float), -a.flipper_rate_max, a.flipper_rate_max)
        pb.setJointMotorControlArray(
            self.body,
            self.flip,
            pb.VELOCITY_CONTROL,
            targetVelocities=list(self.flip_cmd),
            forces=[a.flipper_torque_nm] * N_LEGS,
            physicsClientId=self.client,
        )

    def pre_step(self, dt: float) -> None:
        """Suspension torques and belt friction for the coming physics step."""
        cid, a = self.client, self.act
        states = pb.getJointStates(self.body, self.cant, physicsClientId=cid)
        th = np.array([s[0] for s in states])
        dth = np.array([s[1] for s in states])
        tau = -a.spring_nm_per_rad * (th - self.theta_rest) - a.damper_nms_per_rad * dth
        pb.setJointMotorControlArray(self.body, self.cant, pb.TORQUE_CONTROL, forces=list(tau), physicsClientId=cid)
        self.belt = a.belt_after(self.belt, self.belt_cmd, dt)
        self._belt_friction()

    def _belt_friction(self) -> None:
        """A friction force at every contact of the belts, from the belt model (see :func:`belt_forces`).

        Contacts of one track can face different ways (the ground and a step's face),
        so each keeps its own normal. The slip is taken from the heavy body's motion
        plus the commanded flipper rate, not from the light track link's own velocity,
        which an explicit friction force would excite.
        """
        cid = self.client
        contacts = [
            (t, c)
            for c in pb.getContactPoints(bodyA=self.body, physicsClientId=cid)
            if c[9] > 0.0 and (t := self.track_of_link.get(c[3])) is not None
        ]
        if not contacts:
            self.slip[:] = 0.0
            self.scrub[:] = 0.0
            self.load[:] = 0.0
            return
        frames = [
            (*pb.getMatrixFromQuaternion(ls[1]), *ls[4])
            for ls in pb.getLinkStates(self.body, self.flip, physicsClientId=cid)
        ]
        rows = np.array([(t, c[9], *c[5], *c[7], *frames[t]) for t, c in contacts])
        base_pos, _ = pb.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        base_v, base_w = pb.getBaseVelocity(self.body, physicsClientId=cid)
        body = np.array([base_pos, base_v, base_w])
        kernel = belt_kernel()
        force, self.load[:], self.slip[:], self.scrub[:] = kernel(
            rows, body, self.belt, self.flip_cmd, self.act, self.weight
        )
        for (t, c), f in zip(contacts, force.tolist(), strict=True):
            pb.applyExternalForce(self.body, self.flip[t], f, c[5], pb.WORLD_FRAME, physicsClientId=cid)

    def state(self, t: float) -> State:
        cid = self.client
        pos, quat = pb.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        vel, omega = pb.getBaseVelocity(self.body, physicsClientId=cid)
        rot = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
        order = [j for i in range(N_LEGS) for j in (self.cant[i], self.flip[i])]
        js = pb.getJointStates(self.body, order, physicsClientId=cid)
        ends = np.array([s[4] for s in pb.getLinkStates(self.body, self.ends, physicsClientId=cid)])
        return State(
            t=t,
            pos=np.array(pos),
            rpy=np.array(pb.getEulerFromQuaternion(quat)),
            vel=np.array(vel),
            omega_body=rot.T @ np.array(omega),
            theta=np.array([s[0] for s in js]),
            dtheta=np.array([s[1] for s in js]),
            ends=ends,
            belt=self.belt.copy(),
            slip=self.slip.copy(),
            scrub=self.scrub.copy(),
            load=self.load.copy(),
        )

    def tipped(self, s: State) -> bool:
        """Rolled or pitched past 60 degrees: the machine is lost."""
        return bool(abs(s.rpy[0]) > math.radians(60) or abs(s.rpy[1]) > math.radians(60))
