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

Suspension. The cantilever joints carry no motor: a spring and a damper act on
them every physics step, so they deflect under load; their angles and rates
are what the controller receives as the passive joint state.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from models.sixtrack.params import N_LEGS, SixTrackParams
from models.sixtrack.urdf import write_urdf
from sim.world import cross


def _row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1, keepdims=True)`` by the same arithmetic, without its argument handling
    (three calls per physics step)."""
    return np.sqrt(np.add.reduce(x * x, axis=1, keepdims=True))


@dataclass(frozen=True)
class Actuation:
    """Motor, belt and suspension constants of the simulated machine.

    The belt speed and flipper rate limits default to the model's own (``[limits]`` in
    ``params.toml``, see :meth:`for_model`): every controller drives the same motors, and the
    generated controller plans within the limits the machine really has.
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
        """The machine with the model's belt speed and flipper rate limits."""
        return cls(track_speed_max=p.v_track_max, flipper_rate_max=p.flipper_rate_max)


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
    load: np.ndarray  # (6,) normal force of the ground on each track [N]; 0 if airborne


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
        self.belt += (self.belt_cmd - self.belt) * min(1.0, dt / a.belt_lag_s)
        self._belt_friction()

    def _belt_friction(self) -> None:
        """A friction force at every contact of the belts, from the belt model (vectorised over contacts).

        Contacts of one track can face different ways (the ground and a step's face),
        so each keeps its own normal. The slip is taken from the heavy body's motion
        plus the commanded flipper rate, not from the light track link's own velocity,
        which an explicit friction force would excite.
        """
        cid, a = self.client, self.act
        self.slip[:] = 0.0
        self.load[:] = 0.0
        rows = [
            (self.track_of_link[c[3]], c[3], c[9], *c[5], *c[7])
            for c in pb.getContactPoints(bodyA=self.body, physicsClientId=cid)
            if c[9] > 0.0 and c[3] in self.track_of_link
        ]
        if not rows:
            return
        data = np.array(rows)
        idx = data[:, 0].astype(int)
        link_of = data[:, 1].astype(int)
        n_force = data[:, 2]
        pt = data[:, 3:6]
        n = data[:, 6:9] / _row_norms(data[:, 6:9])  # ground -> track
        # an impact can report a normal force many times the machine's weight for one step; a belt
        # cannot grip with more than the whole weight, so each track's friction uses at most that
        per_track = np.bincount(idx, weights=n_force, minlength=N_LEGS)
        n_force = n_force * np.minimum(1.0, self.weight / np.maximum(per_track, 1e-9))[idx]
        links = sorted(set(link_of.tolist()))
        states = pb.getLinkStates(self.body, links, physicsClientId=cid)
        frame = {
            j: (np.array(pb.getMatrixFromQuaternion(ls[1])).reshape(3, 3), np.array(ls[4]))
            for j, ls in zip(links, states, strict=True)
        }
        rot = np.array([frame[j][0] for j in link_of])
        origin = np.array([frame[j][1] for j in link_of])
        x_t, y_t = rot[:, :, 0], rot[:, :, 1]
        v_belt = np.where(idx % 2 == 0, self.belt[1], self.belt[0])
        base_pos, _ = pb.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        base_v, base_w = (np.array(x) for x in pb.getBaseVelocity(self.body, physicsClientId=cid))

        def dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
            return np.einsum("ij,ij->i", u, v)[:, None]

        m = -n - dot(-n, y_t) * y_t  # outward normal of the belt contour at the contact
        m /= np.maximum(_row_norms(m), 1e-9)
        belt_dir = cross(y_t, m)  # belt surface motion per unit belt speed
        v_pt = base_v + cross(base_w, pt - np.array(base_pos))
        v_pt += self.flip_cmd[idx][:, None] * cross(y_t, pt - origin)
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
        for j, f, q in zip(link_of, force, pt, strict=True):
            pb.applyExternalForce(self.body, int(j), f.tolist(), q.tolist(), pb.WORLD_FRAME, physicsClientId=cid)
        self.load[:] = np.bincount(idx, weights=n_force, minlength=N_LEGS)
        for k, comp in enumerate((s_long[:, 0], s_lat[:, 0])):
            self.slip[:, k] = np.bincount(idx, weights=n_force * comp, minlength=N_LEGS) / np.maximum(self.load, 1e-9)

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
            load=self.load.copy(),
        )

    def tipped(self, s: State) -> bool:
        """Rolled or pitched past 60 degrees: the machine is lost."""
        return bool(abs(s.rpy[0]) > math.radians(60) or abs(s.rpy[1]) > math.radians(60))
