"""One biped scenario in PyBullet at 1 kHz under the generated whole-body controller.

Each tick: PyBullet state -> planner reference (:mod:`sim.biped.dcm`) -> ``biped_wbc_step`` (generated
QP data, embedded solver: the torques ``tau_d``) and ``biped_ik_step`` (the IK QP: planned joint
angles and rates) -> the joint servo law ``joint_servo`` -> joint torques. ``position`` control instead
sends the IK's angles and rates to PyBullet's stiff (implicit) position servos, without the torques:
the paper's comparison of position and force control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data

from models.biped import load_params, standing_q
from models.biped.wbc import REF_LAYOUT, ref_slices
from models.common.rbd import GRAVITY
from models.common.urdf import parse
from sim.biped.control import WBCController
from sim.biped.dcm import FOOT_LENGTH, FOOT_WIDTH, Gait, Plan, Ref, side
from sim.biped.robot import URDF, Biped, perturbed_urdf

DT = 1e-3
#: The ankle frame in a flat foot's sole-centre coordinates (the URDF's foot box and sole frames).
ANKLE_FROM_SOLE = np.array([-0.03, 0.0, 0.075])
FALL_HEIGHT = 0.6  # pelvis below this: fallen
#: PyBullet's implicit position servos (position and velocity gains) for position control.
POSITION_GAINS = (0.3, 1.0)
SETTLE_S = 0.3  # the robot is dropped onto its soles at t = 0; force peaks count after this


@dataclass(frozen=True)
class Scenario:
    name: str
    control: str = "torque"  # or "position"
    extra_mass: float = 0.0  # the simulated robot is this much heavier than the model
    com_ahead: float = 0.0  # the simulated CoM is this far ahead of the model's
    push_n: float = 0.0  # along +x on the torso ...
    push_t: float = 1.5  # ... from this time ...
    push_s: float = 0.1  # ... for this long
    push_dir_deg: float = 0.0  # the push's direction in the ground plane, from +x (forward) towards +y (left)
    adjust: bool = True  # the step adjuster moves the swing foot's landing point and time from the measured DCM
    stand: float = 0.0  # > 0: stand still this long [s] instead of walking
    gait: Gait = field(default_factory=Gait)


@dataclass
class Log:
    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    dcm: list[np.ndarray] = field(default_factory=list)
    dcm_ref: list[np.ndarray] = field(default_factory=list)
    vrp_ref: list[np.ndarray] = field(default_factory=list)
    cop: list[np.ndarray] = field(default_factory=list)
    foot_fz: list[np.ndarray] = field(default_factory=list)
    feet: list[np.ndarray] = field(default_factory=list)
    tau: list[np.ndarray] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)
    status: list[int] = field(default_factory=list)
    ik_status: list[int] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    tick_us: list[float] = field(default_factory=list)
    inputs: list[dict[str, np.ndarray]] = field(default_factory=list)
    ik: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # planned configuration, velocities

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in vars(self).items() if k not in ("inputs", "ik")}


def start_pose(frame_pose) -> np.ndarray:
    """The standing pose with the soles on z = 0 (``frame_pose``: the library's function)."""
    q0 = standing_q()
    p = frame_pose(q=q0)["p"]
    q0[2] -= p[3:, 2].min()
    return q0


def reference(ref) -> np.ndarray:
    """The packed reference vector of :mod:`models.biped.wbc` from a planner sample."""
    s = ref_slices()
    out = np.zeros(sum(n for _, n in REF_LAYOUT))
    out[s["com"]] = ref.com
    out[s["com_vel"]] = ref.com_vel
    out[s["com_acc"]] = ref.com_acc
    out[s["dcm"]] = ref.dcm[0:2]
    out[s["dcm_vel"]] = ref.dcm_vel[0:2]
    for foot in ("l", "r"):
        pos, vel, acc = ref.feet[foot]
        out[s[f"{foot}_foot"]] = np.concatenate([pos + ANKLE_FROM_SOLE, vel, acc])
    out[s["contact"]] = [float(c) for c in ref.contact]
    out[s["share"]] = ref.support_share
    return out


def support_polygon(foot_xy: list[np.ndarray]) -> list[np.ndarray]:
    """Corners of the loaded feet's soles (flat feet, heading zero)."""
    hx, hy = FOOT_LENGTH / 2, FOOT_WIDTH / 2
    return [c + np.array([sx * hx, sy * hy]) for c in foot_xy for sx in (-1, 1) for sy in (-1, 1)]


def inside_hull(point: np.ndarray, pts: list[np.ndarray], margin: float = 1e-3) -> bool:
    """Whether ``point`` lies in the convex hull of ``pts`` (2-D), within ``margin``."""
    p = np.asarray(pts)
    hull = _hull(p)
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        edge, rel = b - a, point - a
        if edge[0] * rel[1] - edge[1] * rel[0] < -margin * np.linalg.norm(edge):
            return False
    return True


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _hull(p: np.ndarray) -> np.ndarray:
    pts = sorted(map(tuple, p))
    if len(pts) <= 2:
        return np.asarray(pts)

    def half(seq):
        out: list = []
        for q in seq:
            while len(out) >= 2 and _cross(np.subtract(out[-1], out[-2]), np.subtract(q, out[-2])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.asarray(lower[:-1] + upper[:-1])


def run(
    sc: Scenario, controller: WBCController, out_dir: Path | None = None, t_max: float | None = None
) -> tuple[dict, Log]:
    """Simulate ``sc``; returns its metrics and the log."""
    frame_pose = controller.lib.functions["frame_pose"]  # the generated C: no symbolic model to build per run
    step_adjust = controller.lib.functions["step_adjust"]
    q0 = start_pose(frame_pose)
    gait = replace(sc.gait, z_com=load_params().z_com)  # the controller's pendulum and the plan's agree
    feet = frame_pose(q=q0)["p"][1:3] - ANKLE_FROM_SOLE
    if sc.stand > 0.0:
        plan = Plan.standing(gait, feet[0], feet[1], sc.stand)
    else:
        plan = Plan(gait, start_left=feet[0], start_right=feet[1])
    urdf = URDF
    if sc.extra_mass or sc.com_ahead:
        urdf = perturbed_urdf((out_dir or Path("out")) / f".{sc.name}.urdf", sc.extra_mass, sc.com_ahead)
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -GRAVITY, physicsClientId=client)
        pb.setTimeStep(DT, physicsClientId=client)
        pb.setPhysicsEngineParameter(numSolverIterations=50, physicsClientId=client)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
        pb.loadURDF("plane.urdf", physicsClientId=client)
        robot = Biped(client, q0, urdf)
        controller.reset()
        q_d = q0.copy()
        limits = np.array([j.effort for j in parse(urdf).moving], dtype=float)
        log = Log()
        fell = False
        fz = np.zeros(2)  # the last tick's measured normal force on each sole
        # to the end of the plan, which a step adjustment may delay (at most twice the nominal walk)
        longest = round((t_max if t_max is not None else 2 * plan.duration) / DT)
        k = 0
        while k < (longest if t_max is not None else min(round(plan.duration / DT), longest)):
            t = k * DT
            k += 1
            q, v = robot.state()
            r = plan.at(t)
            ref = reference(r)
            tick = controller.step(q, v, ref)
            if sc.adjust:
                plan = adjust_step(plan, step_adjust, r, t, tick.dcm)
                plan = touch_down_sooner(plan, r, t, tick.dcm, fz)
                plan = lift_sooner(plan, r, t, tick.dcm)
                if sc.stand > 0.0:
                    plan = recovery_step(plan, r, t, tick.dcm)
            log.tick_us.append(tick.wall_us)
            log.x.append(tick.x)
            ik_status, q_next, v_d = controller.ik(q_d, ref)
            log.q_ref.append(q_d[7:].copy())
            log.ik_status.append(ik_status)
            log.ik.append((q_d.copy(), v_d))
            if sc.control == "position":
                robot.apply_positions(q_d[7:], v_d[6:], POSITION_GAINS[0], POSITION_GAINS[1], limits)
            else:
                servo = controller.servo(q=q[7:], v=v[6:], q_d=q_d[7:], v_d=v_d[6:], tau_d=tick.tau)["tau"]
                robot.apply_torques(np.ravel(servo))
            q_d = q_next
            if sc.push_n and sc.push_t <= t < sc.push_t + sc.push_s:
                a = np.radians(sc.push_dir_deg)
                robot.push(sc.push_n * np.array([np.cos(a), np.sin(a), 0.0]))
            contacts = robot.foot_contacts()
            fz = np.array([c.force[2] for c in contacts])
            cop = _total_cop(contacts)
            log.t.append(t)
            log.q.append(q)
            log.inputs.append(dict(controller.last_inputs))
            log.dcm.append(tick.dcm)
            log.dcm_ref.append(r.dcm[0:2])
            log.vrp_ref.append(r.vrp[0:2])
            log.cop.append(cop)
            log.foot_fz.append(fz)
            log.feet.append(robot.foot_positions())
            log.tau.append(tick.tau)
            log.status.append(tick.status)
            log.iterations.append(tick.qp_iterations)
            pb.stepSimulation(physicsClientId=client)
            if q[2] < FALL_HEIGHT:
                fell = True
                break
    finally:
        pb.disconnect(client)
    return metrics(sc, plan, log, fell), log


#: [m], [s]: a step adjustment smaller than this in place and in time leaves the plan as it is
ADJUST_TOL = (1e-3, 1e-3)


def adjust_step(plan: Plan, step_adjust, ref: Ref, t: float, dcm: np.ndarray) -> Plan:
    """``plan`` (``ref`` its references at ``t``) with the step in single support at ``t`` moved where
    the generated step adjuster puts it for the measured DCM ``dcm`` (x, y); the plan itself when no
    step is in single support, the adjuster keeps it, or its answer is not finite (a NaN measurement)."""
    k = plan.step_at(t)
    if k is None:
        return plan
    foot, hold = plan.footholds[k]
    td = plan.touch_down[k]
    out = step_adjust(
        dcm=dcm,
        stance=plan.stance[k][0:2],
        swing=ref.feet[foot][0][0:2],
        u_nom=hold[0:2],
        b_nom=plan.touch_down_dcm[k][0:2] - hold[0:2],
        t_nom=td - t,
        elapsed=t - plan.lift_off[k],
        side=side(foot),
        psi=0.0,
    )
    land, t_left = np.ravel(out["u"]), float(np.ravel(out["t_left"])[0])
    if not (np.all(np.isfinite(land)) and math.isfinite(t_left)):
        return plan
    if np.linalg.norm(land - hold[0:2]) <= ADJUST_TOL[0] and abs(t + t_left - td) <= ADJUST_TOL[1]:
        return plan
    return plan.adjusted(t, land, t + max(t_left, DT))


def _pushed(ref: Ref, dcm: np.ndarray, by: float) -> bool:
    """Whether the measured DCM ``dcm`` (x, y) is more than ``by`` [m] from the plan's (``ref``); not
    for a non-finite measurement."""
    return bool(np.linalg.norm(dcm - ref.dcm[0:2]) > by)


def touch_down_sooner(plan: Plan, ref: Ref, t: float, dcm: np.ndarray, fz: np.ndarray) -> Plan:
    """In the last ``gait.contact_window`` of a single support, the measured DCM ``dcm`` (x, y)
    ``gait.early_dcm`` or more off the plan's (``ref`` at ``t``: pushed): ``plan`` with the swing
    foot landing now, on its foothold, once its sole carries more than ``gait.contact_fz`` (``fz``:
    the measured normal forces, left and right); the plan itself otherwise, and for a non-finite
    measurement.

    A push makes the body sink or tilt towards the swing foot, which then meets the ground before the
    plan's touch-down; until the plan says it has landed, the controller keeps the weight off it. On
    the plan (a walk not pushed, or a heavier robot than the model) the plan's touch-down stands."""
    g = plan.gait
    k = plan.step_at(t)
    if k is None:
        return plan
    td = plan.touch_down[k]
    if not (td - g.contact_window < t < td - 2 * DT):
        return plan
    if not fz[0 if plan.footholds[k][0] == "l" else 1] > g.contact_fz:  # NaN: not loaded
        return plan
    if not _pushed(ref, dcm, g.early_dcm):
        return plan
    return plan.landed(t, t + DT)


def lift_sooner(plan: Plan, ref: Ref, t: float, dcm: np.ndarray) -> Plan:
    """In a double support between two steps (a walk's, or a standing recovery's): ``plan`` with the
    next step lifting off ``gait.early_lead`` from now once the measured DCM ``dcm`` (x, y) is
    ``gait.early_dcm`` from the plan's (``ref`` at ``t``) and either less than ``gait.early_margin``
    inside the next stance sole's edge away from the swing foot, or beyond it, or less than
    ``gait.early_toe`` inside its toe or heel, or beyond; the plan itself otherwise, and for a
    non-finite measurement.

    A push towards the stance foot's side is answered by two steps, the swing foot beside the stance
    foot and then the stance foot out (the feet may not cross); every moment waited before the first
    costs the second its reach. In the walk's own double support (at least half ``gait.t_ds``: not
    the short one after an adjusted step), such a push sideways or forward and sideways (its
    deviation back at most ``1 / gait.restep_ratio`` of the sideways one) is answered sooner: the
    foot that landed last, on the push's side, steps out again at once, and the swing foot closes
    beside it (:meth:`Plan.restepped`, planned ``gait.recover_ss`` long and ``2 dev`` out, where the
    step adjuster takes it over). A push forward or back, past what the stance ankle can hold, lifts
    the swing foot as soon."""
    g = plan.gait
    j = plan.next_step(t)
    if j is None or plan.lift_off[j] - t <= g.early_lead or not np.all(np.isfinite(dcm)):
        return plan
    if not _pushed(ref, dcm, g.early_dcm):
        return plan
    out = (dcm[1] - plan.stance[j][1]) * side(plan.footholds[j][0]) <= g.early_margin - 0.5 * FOOT_WIDTH
    along = abs(dcm[0] - plan.stance[j][0]) > 0.5 * FOOT_LENGTH - g.early_toe
    if not (out or along):  # the ankles still hold it
        return plan
    dev = dcm - ref.dcm[0:2]
    full = plan.lift_off[j] - plan.touch_down[j - 1] >= 0.5 * g.t_ds
    if out and full and math.isfinite(g.restep_ratio) and abs(dev[1]) >= g.restep_ratio * max(0.0, -dev[0]):
        lift = t + g.early_lead
        return plan.restepped(t, plan.footholds[j - 1][1][0:2] + 2.0 * dev, lift, lift + g.recover_ss)
    return plan.lifted(t, t + g.early_lead)


def recovery_step(plan: Plan, ref: Ref, t: float, dcm: np.ndarray) -> Plan:
    """Standing (a plan of no steps), ``plan`` with a recovery step once the measured DCM ``dcm``
    (x, y) is ``gait.recover_dcm`` from the plan's (``ref`` at ``t``) and less than
    ``gait.recover_margin`` inside the feet's support polygon, or outside it (where the ankles can no
    longer bring it back); the plan itself otherwise, and for a non-finite measurement.

    The foot that steps: for a push mostly sideways, the foot on that side, which the DCM is moving
    onto (the other cannot cross); otherwise the foot away from it, which carries less weight. It is
    planned to land where the DCM's deviation, doubled, points from where it stands; the step adjuster
    moves it from there, and its time, as for any step."""
    g = plan.gait
    if plan.footholds or not np.all(np.isfinite(dcm)):
        return plan
    if not _pushed(ref, dcm, g.recover_dcm):
        return plan
    dev = dcm - ref.dcm[0:2]
    if inside_hull(dcm, support_polygon([ref.feet[f][0][0:2] for f in ("l", "r")]), margin=-g.recover_margin):
        return plan
    onto = "l" if dev[1] > 0.0 else "r"
    foot = onto if abs(dev[1]) > abs(dev[0]) else ("r" if onto == "l" else "l")  # sideways, or the lighter foot
    land = plan.start[foot][0:2] + 2.0 * dev
    lift = t + g.recover_shift
    return plan.recovery(t, foot, land, lift, lift + g.recover_ss)


def _total_cop(contacts) -> np.ndarray:
    fz = sum(c.force[2] for c in contacts if np.all(np.isfinite(c.cop)))
    if fz <= 1e-6:
        return np.full(2, np.nan)
    return sum(c.force[2] * c.cop for c in contacts if np.all(np.isfinite(c.cop))) / fz


#: [s] the pelvis's mean horizontal speed over the log's last this long is its speed at the end
END_WINDOW_S = 0.2


def _end_speed(log: Log) -> float:
    """The pelvis's mean horizontal speed over the last :data:`END_WINDOW_S` of the log [m/s]."""
    n = round(END_WINDOW_S / DT)
    if len(log.q) <= n:
        return float("nan")
    a, b = np.asarray(log.q[-n - 1])[0:2], np.asarray(log.q[-1])[0:2]
    return float(np.linalg.norm(b - a) / (n * DT))


def metrics(sc: Scenario, plan: Plan, log: Log, fell: bool) -> dict:
    """The scenario's figures (``metrics.json``)."""
    t = np.asarray(log.t)
    feet = np.asarray(log.feet) - ANKLE_FROM_SOLE  # sole centres
    fz = np.asarray(log.foot_fz)
    landed = 0
    for (foot, hold), td in zip(plan.footholds, plan.touch_down, strict=True):
        k = round((td + 0.1) / DT)
        if fell or k >= len(t):
            break
        if np.linalg.norm(feet[k, 0 if foot == "l" else 1, 0:2] - hold[0:2]) <= 0.05:
            landed += 1
    err = np.linalg.norm(np.asarray(log.dcm) - np.asarray(log.dcm_ref), axis=1)
    outside = 0
    loaded = fz > 5.0
    cop = np.asarray(log.cop)
    for k in range(len(t)):
        if not loaded[k].any() or not np.all(np.isfinite(cop[k])):
            continue
        poly = support_polygon([feet[k, i, 0:2] for i in range(2) if loaded[k, i]])
        outside += not inside_hull(cop[k], poly)
    steady = np.all(loaded[1:] == loaded[:-1], axis=1) & np.all(np.isfinite(cop[1:]) & np.isfinite(cop[:-1]), axis=1)
    cop_rate = np.linalg.norm(np.diff(cop, axis=0), axis=1)[steady] / DT if len(t) > 1 else np.zeros(0)
    status = np.asarray(log.status)
    tick = np.asarray(log.tick_us)
    return {
        "scenario": sc.name,
        "control": sc.control,
        "fell": bool(fell),
        "steps_completed": landed,
        "steps_planned": len(plan.footholds),
        "time_s": float(t[-1] + DT) if len(t) else 0.0,
        "rms_dcm_err_m": float(np.sqrt(np.mean(err**2))),
        "max_dcm_err_m": float(err.max()),
        "cop_outside_support_s": outside * DT,
        "cop_rate_rms_m_s": float(np.sqrt(np.mean(cop_rate**2))) if cop_rate.size else 0.0,
        "peak_foot_force_n": float(fz[t >= SETTLE_S].max()) if np.any(t >= SETTLE_S) else 0.0,
        "qp_fail_ticks": int(np.count_nonzero(status != 0)),
        "ik_fail_ticks": int(np.count_nonzero(np.asarray(log.ik_status) != 0)),
        "qp_iterations_median": float(np.median(log.iterations)),
        "qp_iterations_max": int(np.max(log.iterations)),
        "qp_time_us_median": float(np.median(tick)),
        "qp_time_us_p99": float(np.percentile(tick, 99)),
        "ticks": len(t),
        "end_speed_m_s": _end_speed(log),
        "push_n": sc.push_n,
    }
