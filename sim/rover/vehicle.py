"""The simulated rover: a chassis on four wheels, a body on a roll joint, tyres with sideslip.

Bodies (built from ``models/rover/params.toml``): the chassis frame with the four wheels is the
unsprung mass; the body hangs on a roll joint along the chassis's x axis at the roll-centre height,
held by a spring and damper applied every physics step. The front wheels steer (Ackermann angles from
the bicycle angle) through an actuator with a pure delay and a first-order lag; the rear wheels are
driven through a lagged speed loop.

Tyres. Bullet's contact friction is a constraint: it lets a tyre slip sideways only once the whole
friction force is used, so a rolling wheel has no sideslip angle below the grip limit (an infinite
cornering stiffness). The wheels' own friction is therefore off, and each wheel gets the force of a
linear tyre inside a friction cone at its contact, from the normal force PyBullet computes: lateral
``-C alpha`` with the sideslip ``alpha`` of the wheel's contact point, longitudinal from the drive slip
(rear) and rolling resistance, the pair scaled back onto ``mu N`` when it leaves the cone. ``C`` and
``mu`` belong to the ground under the wheel (``Ground``). Contact velocities come from the chassis's
motion in the ground plane (the light chassis's roll and pitch rates, and the wheels' own links,
would feed their jitter back through the tyre forces).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from base.errors import BadValueError
from models.common.params import num, read_toml
from models.rover.params import PARAMS_FILE, G, RoverParams
from sim.world import cross

#: Wheel order: front left, front right, rear left, rear right.
WHEELS = ("fl", "fr", "rl", "rr")
LEFT = (0, 2)
RIGHT = (1, 3)


@dataclass(frozen=True)
class Surface:
    """A ground type: cornering stiffness per wheel, longitudinal stiffness, friction coefficient."""

    name: str
    c_alpha: float  # [N/rad] per wheel
    c_long: float  # [N] per unit slip ratio, per wheel
    mu: float
    color: tuple[float, float, float, float]


ASPHALT = Surface("asphalt", 7000.0, 30000.0, 1.0, (0.35, 0.35, 0.38, 1.0))
GRASS = Surface("grass", 3000.0, 15000.0, 0.6, (0.3, 0.55, 0.25, 1.0))


@dataclass(frozen=True)
class Ground:
    """Rectangular patches of surfaces over a default; the first patch holding a point wins."""

    default: Surface
    patches: tuple[tuple[Surface, tuple[float, float, float, float]], ...] = ()  # (surface, (x0, x1, y0, y1))

    def at(self, x: float, y: float) -> Surface:
        for surface, (x0, x1, y0, y1) in self.patches:
            if x0 <= x <= x1 and y0 <= y <= y1:
                return surface
        return self.default


@dataclass(frozen=True)
class SimParams:
    """What only the simulated vehicle needs (``[sim]`` of ``params.toml``)."""

    Iy: float
    wheel_radius: float
    wheel_width: float
    wheel_mass: float
    motor_tau: float
    wheel_k: float = 2.0e5  # [N/m] vertical stiffness of each wheel's spring
    wheel_c: float = 4.0e3  # [N s/m] its damping
    accel_max: float = 2.0  # [m/s^2] the traction motors' acceleration limit
    slip_max: float = 0.3  # [m/s] traction control: rear wheel speed within this of the ground speed
    normal_tau: float = 0.01  # [s] smoothing of the normal force in the friction cone
    rolling_resistance: float = 0.015
    v_reg: float = 0.5  # [m/s] speed floor of the slip angle and slip ratio (tyres are viscous below it)


def load_sim_params() -> SimParams:
    t = read_toml(PARAMS_FILE)
    return SimParams(
        Iy=num(t, "sim", "Iy_kgm2", positive=True),
        wheel_radius=num(t, "sim", "wheel_radius_m", positive=True),
        wheel_width=num(t, "sim", "wheel_width_m", positive=True),
        wheel_mass=num(t, "sim", "wheel_mass_kg", positive=True),
        motor_tau=num(t, "sim", "motor_tau_s", positive=True),
    )


def contact_llt(normal: np.ndarray) -> float:
    """Lateral load transfer from the wheels' normal forces (WHEELS order), (right - left) / total."""
    total = float(np.sum(normal))
    return float((np.sum(normal[list(RIGHT)]) - np.sum(normal[list(LEFT)])) / total) if total > 0 else 0.0


@dataclass
class Truth:
    """Ground truth of one instant (world frame unless said)."""

    rear: np.ndarray  # (2,) rear axle centre
    yaw: float
    yaw_rate: float
    speed: float  # of the rear axle centre
    alpha: np.ndarray  # (2,) front and rear sideslip angles (the model's definitions)
    roll: float
    roll_rate: float
    a_lat: float  # lateral acceleration of the chassis (yaw frame) [m/s^2]
    normal: np.ndarray  # (4,) wheel normal forces [N], WHEELS order
    delta: float  # actual bicycle steering angle
    surface: str  # ground under the rear axle centre

    @property
    def llt(self) -> float:
        return contact_llt(self.normal)


class Rover:
    """The vehicle in a PyBullet client; :meth:`pre_step` before every ``stepSimulation``."""

    def __init__(
        self,
        client: int,
        p: RoverParams,
        sp: SimParams,
        ground: Ground,
        pose: tuple[float, float, float],
        dt: float,
        ground_z: float = 0.0,
    ) -> None:
        self.cid, self.p, self.sp, self.ground, self.dt = client, p, sp, ground, dt
        self.body = self._build(pose, ground_z)
        self.delta_cmd = 0.0
        self.delta = 0.0  # actuator output (bicycle angle)
        self._delay: deque[float] = deque([0.0] * max(0, round(p.delay / dt)))
        self.v_cmd = 0.0
        self.wheel_speed = 0.0  # rear wheels' surface speed [m/s]
        self._prev_vel = np.zeros(3)
        self.normal = np.zeros(4)
        self._n_smooth = np.zeros(4)
        self.tyre_force = np.zeros((4, 2))  # last applied (longitudinal, lateral) per wheel [N]
        self.tyre_cap = np.zeros(4)  # its cone's radius, mu N

    # --- construction ------------------------------------------------------------------------------

    def _build(self, pose: tuple[float, float, float], ground_z: float) -> int:
        p, sp, cid = self.p, self.sp, self.cid
        r, w = sp.wheel_radius, sp.wheel_width
        chassis_mass = p.m_u - 4 * sp.wheel_mass
        if chassis_mass <= 0:
            raise BadValueError("params.toml: [sim] wheel_mass_kg leaves no mass for the chassis frame")
        # frames: the base (chassis) origin is under the CoM at wheel-centre height
        wheel_xy = [(p.a, p.d / 2), (p.a, -p.d / 2), (-p.b, p.d / 2), (-p.b, -p.d / 2)]
        wheel_iz = sum(sp.wheel_mass * (x**2 + y**2) for x, y in wheel_xy)
        chassis_iz = chassis_mass * (p.L**2 + p.d**2) / 12
        body_iz = p.Iz - wheel_iz - chassis_iz
        if body_iz <= 0:
            raise BadValueError("params.toml: Iz_kgm2 is smaller than the wheels' and chassis's own yaw inertia")
        col_chassis = pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=[p.L / 2, p.d / 2 - w, 0.04], physicsClientId=cid
        )
        vis_chassis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[p.L / 2, p.d / 2 - w, 0.04], rgbaColor=[0.2, 0.2, 0.2, 1], physicsClientId=cid
        )
        body_half = [0.8, 0.45, 0.2]
        at_com = [0.0, 0.0, p.h]
        col_body = pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=body_half, collisionFramePosition=at_com, physicsClientId=cid
        )
        vis_body = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=body_half,
            visualFramePosition=at_com,
            rgbaColor=[0.8, 0.45, 0.1, 1],
            physicsClientId=cid,
        )
        # wheels touch the ground through a sphere: one contact point with the ground's normal (a
        # cylinder's rim contacts jump between points); the cylinder is drawn
        col_wheel = pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, physicsClientId=cid)
        vis_wheel = pb.createVisualShape(
            pb.GEOM_CYLINDER, radius=r, length=w, visualFrameOrientation=pb.getQuaternionFromEuler([np.pi / 2, 0, 0]),
            rgbaColor=[0.1, 0.1, 0.1, 1], physicsClientId=cid,
        )  # fmt: skip
        # links: 0 body (roll joint), 1-4 wheels fl, fr, rl, rr on stiff vertical springs (with four
        # rigid contacts the load split would be statically indeterminate, the solver's split arbitrary)
        n = 5
        masses = [p.m_s] + [sp.wheel_mass] * 4
        cols = [col_body] + [col_wheel] * 4
        viss = [vis_body] + [vis_wheel] * 4
        pos = [[0, 0, p.h_rc - r]] + [[x, y, 0] for x, y in wheel_xy]
        types = [pb.JOINT_REVOLUTE] + [pb.JOINT_PRISMATIC] * 4
        axes = [[1, 0, 0]] + [[0, 0, 1]] * 4
        inertial_pos = [[0, 0, p.h]] + [[0, 0, 0]] * 4
        x, y, yaw = pose
        body = pb.createMultiBody(
            baseMass=chassis_mass,
            baseCollisionShapeIndex=col_chassis,
            baseVisualShapeIndex=vis_chassis,
            basePosition=[x, y, ground_z + r + 0.005],
            baseOrientation=pb.getQuaternionFromEuler([0, 0, yaw]),
            linkMasses=masses,
            linkCollisionShapeIndices=cols,
            linkVisualShapeIndices=viss,
            linkPositions=pos,
            linkOrientations=[[0, 0, 0, 1]] * n,
            linkInertialFramePositions=inertial_pos,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=types,
            linkJointAxis=axes,
            physicsClientId=cid,
        )
        # PyBullet orders links depth first; find ours by their joints' names (joint1 .. joint7 as built)
        index = {pb.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j for j in range(n)}
        # inertias: the body's from the parameters; the chassis's and wheels' PyBullet computes from shapes
        pb.changeDynamics(body, index["joint1"], localInertiaDiagonal=[p.Ix, sp.Iy, body_iz], physicsClientId=cid)
        # the chassis carries the axles' inertia (the wheels slide on their springs and add none to its
        # roll and pitch); without it the chassis's roll is a light, stiff mode
        axle = [p.m_u * (p.d / 2) ** 2, p.m_u * (p.L / 2) ** 2, chassis_iz]
        pb.changeDynamics(body, -1, localInertiaDiagonal=axle, physicsClientId=cid)
        # forces applied from outside do not wake a sleeping body: it must never sleep
        pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=cid)
        pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        for link in range(-1, n):  # (one call per property: PyBullet skips a link's call that also sets damping)
            pb.changeDynamics(body, link, lateralFriction=0.0, physicsClientId=cid)
            pb.changeDynamics(body, link, rollingFriction=0.0, spinningFriction=0.0, physicsClientId=cid)
        self.roll_joint = index["joint1"]
        self.wheel_links = tuple(index[f"joint{k}"] for k in (2, 3, 4, 5))
        for j in (self.roll_joint, *self.wheel_links):
            pb.setJointMotorControl2(body, j, pb.VELOCITY_CONTROL, force=0.0, physicsClientId=cid)
        return body

    # --- actuators ---------------------------------------------------------------------------------

    def command(self, delta: float, v: float) -> None:
        """Steering (bicycle angle, saturated) and rear-wheel speed commands."""
        self.delta_cmd = float(np.clip(delta, -self.p.delta_max, self.p.delta_max))
        self.v_cmd = float(v)

    def _actuators(self) -> None:
        p, dt = self.p, self.dt
        self._delay.append(self.delta_cmd)
        target = self._delay.popleft() if self._delay else self.delta_cmd
        self.delta += dt / p.tau * (target - self.delta)
        # drive: a lagged speed loop with a torque (acceleration) limit and traction control that keeps
        # the rear wheels within a slip margin of the ground speed
        rate = np.clip((self.v_cmd - self.wheel_speed) / self.sp.motor_tau, -self.sp.accel_max, self.sp.accel_max)
        ground = self._ground_speed()
        self.wheel_speed = float(
            np.clip(self.wheel_speed + dt * rate, ground - self.sp.slip_max, ground + self.sp.slip_max)
        )

    def chassis_roll(self) -> float:
        """Roll angle of the chassis (the unsprung frame) relative to the world [rad]."""
        _, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)
        return float(pb.getEulerFromQuaternion(orn)[0])

    def _ground_speed(self) -> float:
        """Forward speed of the chassis over the ground."""
        _, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)
        vel = np.array(pb.getBaseVelocity(self.body, physicsClientId=self.cid)[0])
        fwd = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 0]
        return float(vel @ fwd)

    def wheel_angles(self) -> tuple[float, float]:
        """Front left and right wheel angles from the bicycle angle (Ackermann: the inner wheel turns more)."""
        p, t = self.p, np.tan(self.delta)
        return tuple(float(np.arctan2(p.L * t, p.L - side * p.d / 2 * t)) for side in (1.0, -1.0))  # type: ignore[return-value]

    # --- per-step forces ---------------------------------------------------------------------------

    def pre_step(self) -> None:
        """Actuators, suspension torque and tyre forces for the coming physics step."""
        self._actuators()
        cid, body, p = self.cid, self.body, self.p
        phi, phid = pb.getJointState(body, self.roll_joint, physicsClientId=cid)[:2]
        pb.setJointMotorControl2(
            body, self.roll_joint, pb.TORQUE_CONTROL, force=-p.kr * phi - p.br * phid, physicsClientId=cid
        )
        preload = self.p.m * G / 4
        for j in self.wheel_links:
            z, zd = pb.getJointState(body, j, physicsClientId=cid)[:2]
            force = -preload - self.sp.wheel_k * z - self.sp.wheel_c * zd
            pb.setJointMotorControl2(body, j, pb.TORQUE_CONTROL, force=force, physicsClientId=cid)
        self._tyres()

    def _tyres(self) -> None:
        cid, body, sp = self.cid, self.body, self.sp
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
        vel, omega = (np.array(v) for v in pb.getBaseVelocity(body, physicsClientId=cid))
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        com = np.array(pos)
        steer = self.wheel_angles()
        # slip from the motion in the ground plane: the light chassis's roll and pitch rates would
        # close a stiff loop through the tyre forces applied at the contacts below it
        planar = np.array([vel[0], vel[1], 0.0])
        normals = np.zeros(4)
        self.tyre_force[:] = 0.0
        self.tyre_cap[:] = 0.0
        for k, link in enumerate(self.wheel_links):
            contacts = pb.getContactPoints(bodyA=body, linkIndexA=link, physicsClientId=cid)
            n_raw = sum(c[9] for c in contacts)
            normals[k] = n_raw
            # the cone uses a smoothed, bounded normal force: contact impulses spike, and a spike
            # through the friction cap would feed the next bounce
            self._n_smooth[k] += self.dt / self.sp.normal_tau * (min(n_raw, 2.0 * self.p.m * G) - self._n_smooth[k])
            n_total = self._n_smooth[k]
            if n_raw <= 0 or n_total <= 0:
                continue
            point = sum(np.array(c[6]) * c[9] for c in contacts) / n_raw
            normal = np.array(contacts[0][7])
            heading = rot[:, 0]
            if k < 2:
                a = steer[k]
                heading = rot @ np.array([np.cos(a), np.sin(a), 0.0])
            fwd = heading - normal * (heading @ normal)
            fwd /= np.linalg.norm(fwd)
            lat = cross(normal, fwd)
            v_pt = planar + cross([0.0, 0.0, omega[2]], point - com)
            v_lon, v_lat = float(v_pt @ fwd), float(v_pt @ lat)
            surf = self.ground.at(point[0], point[1])
            ref = max(abs(v_lon), sp.v_reg)
            f_lat = -surf.c_alpha * np.arctan2(v_lat, ref)
            f_lon = -sp.rolling_resistance * n_total * np.tanh(v_lon / 0.1)
            if k >= 2:  # a differential splits the drive: each rear wheel turns at its own track's speed
                spin = self.wheel_speed + (-1.0 if k == 2 else 1.0) * omega[2] * self.p.d / 2
                f_lon += surf.c_long * (spin - v_lon) / max(abs(spin), abs(v_lon), sp.v_reg)
            cap = surf.mu * n_total
            mag = np.hypot(f_lon, f_lat)
            if mag > cap:
                f_lon, f_lat = f_lon * cap / mag, f_lat * cap / mag
            self.tyre_force[k] = (f_lon, f_lat)
            self.tyre_cap[k] = cap
            force = f_lon * fwd + f_lat * lat
            pb.applyExternalForce(body, -1, force.tolist(), point.tolist(), pb.WORLD_FRAME, physicsClientId=cid)
        self.normal = normals

    # --- sensing -----------------------------------------------------------------------------------

    def truth(self) -> Truth:
        """Ground truth now (call after a physics step)."""
        cid, body, p = self.cid, self.body, self.p
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
        vel, omega = (np.array(v) for v in pb.getBaseVelocity(body, physicsClientId=cid))
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
        fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        left = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        com = np.array(pos)
        rear = com - p.b * fwd
        front = com + p.a * fwd
        wz = float(omega[2])
        v_rear = vel + cross([0, 0, wz], rear - com)
        v_front = vel + cross([0, 0, wz], front - com)
        a_r = float(np.arctan2(v_rear @ left, v_rear @ fwd))
        a_f = float(np.arctan2(v_front @ left, v_front @ fwd)) - self.delta
        acc = (vel - self._prev_vel) / self.dt
        self._prev_vel = vel
        phi, phid = pb.getJointState(body, self.roll_joint, physicsClientId=cid)[:2]
        return Truth(
            rear=rear[:2],
            yaw=yaw,
            yaw_rate=wz,
            speed=float(np.hypot(v_rear[0], v_rear[1])),
            alpha=np.array([a_f, a_r]),
            roll=float(phi),
            roll_rate=float(phid),
            a_lat=float(acc @ left),
            normal=self.normal.copy(),
            delta=self.delta,
            surface=self.ground.at(float(rear[0]), float(rear[1])).name,
        )
