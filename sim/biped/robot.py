"""The simulated biped in PyBullet: loaded from ``models/biped/model.urdf``, state in the model's conventions.

PyBullet reports the base's pose and velocity for its inertial frame, in world axes; the model wants
the pelvis link frame and base velocities in the base frame (:mod:`models.common.rbd`). The pelvis's
inertial frame coincides with its link frame, which :class:`Biped` checks. Joints are torque
controlled (PyBullet's default velocity motors are switched off) or position controlled.
Sole forces are summed per foot from the contact points, with their centre of pressure.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from base.errors import BadValueError
from models.common.urdf import parse

URDF = Path(__file__).resolve().parents[2] / "models" / "biped" / "model.urdf"
FOOT_LINKS = ("l_foot", "r_foot")


@dataclass(frozen=True)
class FootContact:
    force: np.ndarray  # total contact force on the foot (world, N)
    cop: np.ndarray  # centre of pressure on the ground (world), NaN when unloaded


class Biped:
    """One biped in a PyBullet world (``client``) on a flat plane."""

    def __init__(
        self,
        client: int,
        q0: np.ndarray,
        urdf: Path = URDF,
    ) -> None:
        self.c = client
        tree = parse(urdf)
        self.joint_names = [j.name for j in tree.moving]
        self.body = pb.loadURDF(
            str(urdf),
            q0[0:3].tolist(),
            q0[3:7].tolist(),
            useFixedBase=False,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        by_name = {}
        link_index = {}
        for i in range(pb.getNumJoints(self.body, physicsClientId=client)):
            info = pb.getJointInfo(self.body, i, physicsClientId=client)
            by_name[info[1].decode()] = i
            link_index[info[12].decode()] = i
        self.joints = [by_name[n] for n in self.joint_names]
        self.links = link_index
        self.feet = [link_index[f] for f in FOOT_LINKS]
        base_inertial = pb.getDynamicsInfo(self.body, -1, physicsClientId=client)[3]
        if np.linalg.norm(base_inertial) > 1e-12:
            raise BadValueError("the base link's inertial frame must coincide with its link frame")
        for link in [-1, *range(pb.getNumJoints(self.body, physicsClientId=client))]:
            pb.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        for f in self.feet:
            pb.changeDynamics(self.body, f, lateralFriction=1.0, physicsClientId=client)
        self.reset(q0)
        self.torque_mode()

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        v = np.zeros(18) if v is None else v
        pb.resetBasePositionAndOrientation(self.body, q[0:3].tolist(), q[3:7].tolist(), physicsClientId=self.c)
        rot = np.array(pb.getMatrixFromQuaternion(q[3:7].tolist())).reshape(3, 3)
        pb.resetBaseVelocity(self.body, (rot @ v[0:3]).tolist(), (rot @ v[3:6]).tolist(), physicsClientId=self.c)
        for k, j in enumerate(self.joints):
            pb.resetJointState(self.body, j, q[7 + k], v[6 + k], physicsClientId=self.c)

    def torque_mode(self) -> None:
        pb.setJointMotorControlArray(
            self.body, self.joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(self.joints), physicsClientId=self.c
        )

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` in the model's conventions."""
        pos, quat = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.c)
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=self.c)
        rot = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
        js = pb.getJointStates(self.body, self.joints, physicsClientId=self.c)
        q = np.concatenate([pos, quat, [s[0] for s in js]])
        v = np.concatenate([rot.T @ np.array(lin), rot.T @ np.array(ang), [s[1] for s in js]])
        return q, v

    def apply_torques(self, tau: np.ndarray) -> None:
        pb.setJointMotorControlArray(
            self.body, self.joints, pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=self.c
        )

    def apply_positions(self, q_des: np.ndarray, v_des: np.ndarray, kp: float, kd: float, limits: np.ndarray) -> None:
        pb.setJointMotorControlArray(
            self.body,
            self.joints,
            pb.POSITION_CONTROL,
            targetPositions=q_des.tolist(),
            targetVelocities=v_des.tolist(),
            positionGains=[kp] * len(self.joints),
            velocityGains=[kd] * len(self.joints),
            forces=limits.tolist(),
            physicsClientId=self.c,
        )

    def push(self, force: np.ndarray) -> None:
        """A force on the torso's centre of mass (world axes), for this physics step."""
        torso = self.links["torso"]
        pos = pb.getLinkState(self.body, torso, physicsClientId=self.c)[0]
        pb.applyExternalForce(self.body, torso, force.tolist(), pos, pb.WORLD_FRAME, physicsClientId=self.c)

    def foot_contacts(self) -> list[FootContact]:
        """Per foot: the total ground force on it and its centre of pressure."""
        out = []
        for f in self.feet:
            total = np.zeros(3)
            moment = np.zeros(2)
            fz = 0.0
            for c in pb.getContactPoints(bodyA=self.body, linkIndexA=f, physicsClientId=self.c):
                # the normal (on the ground, towards the foot) and the two friction directions
                total += c[9] * np.array(c[7]) + c[10] * np.array(c[11]) + c[12] * np.array(c[13])
                moment += c[9] * np.array(c[6][0:2])
                fz += c[9]
            cop = moment / fz if fz > 1e-6 else np.full(2, np.nan)
            out.append(FootContact(total, cop))
        return out

    def foot_positions(self) -> np.ndarray:
        """World positions of the two ankle (foot link) frames."""
        return np.array(
            [pb.getLinkState(self.body, f, computeForwardKinematics=True, physicsClientId=self.c)[4] for f in self.feet]
        )


def total_mass(urdf: Path = URDF) -> float:
    """The robot's mass [kg]: the sum of its links' masses in the URDF."""
    return sum(float(m.get("value", "0")) for m in ET.parse(urdf).getroot().iter("mass"))


def perturbed_urdf(dest: Path, extra_mass: float = 0.0, com_ahead: float = 0.0, urdf: Path = URDF) -> Path:
    """A copy of the URDF with ``extra_mass`` added to the torso and the whole robot's CoM moved
    ``com_ahead`` forward (by moving the torso's centre of mass): the simulated robot the model
    does not know about."""
    tree = ET.parse(urdf)
    total = sum(float(m.get("value", "0")) for m in tree.iter("mass"))
    link = next(ln for ln in tree.iter("link") if ln.get("name") == "torso")
    mass_el, origin = link.find("inertial/mass"), link.find("inertial/origin")
    if mass_el is None or origin is None:
        raise BadValueError(f"{urdf}: the torso needs an inertial with mass and origin")
    m_torso = float(mass_el.get("value", "0")) + extra_mass
    mass_el.set("value", repr(m_torso))
    xyz = [float(x) for x in origin.get("xyz", "0 0 0").split()]
    xyz[0] += com_ahead * (total + extra_mass) / m_torso
    origin.set("xyz", " ".join(repr(x) for x in xyz))
    dest.parent.mkdir(parents=True, exist_ok=True)
    tree.write(dest)
    return dest
