"""Rover equations: kinematics with sliding, yaw and roll dynamics, LLT, observer, steering and speed laws.

Conventions (vehicle frame x forward, y left, z up): the controlled point B is the rear axle centre;
path coordinates are the curvilinear abscissa ``s`` of the closest path point, the lateral deviation
``y`` (left of the path positive) and the angular deviation ``th`` (heading minus path tangent); ``c``
is the path curvature (left turns positive). Sideslip angles are the angles from the vehicle axis to
the velocity of each axle centre (the front one from the wheel plane): in a left turn they are
negative and the tyre forces ``-C alpha`` point left. The roll angle ``phi`` is positive when the body
leans to the right, and ``LLT = (F_right - F_left) / (F_right + F_left)``: positive in a left turn.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.common.linalg import clip, zoh
from models.rover.params import G, RoverParams

Sym = ca.SX


def sat(x: Sym, lo: float | Sym, hi: float | Sym) -> Sym:
    return ca.fmin(ca.fmax(x, lo), hi)


def kin_ext(p: RoverParams, x: Sym, u: Sym, c: Sym) -> Sym:
    """Path-coordinate kinematics of the rear axle with sliding: ``d/dt (s, y, th)``.

    ``u = (v, delta, alpha_F, alpha_R)``: the speed of B, the steering angle and the sideslip angles.
    With no sliding this is the rolling-without-slipping bicycle in path coordinates.
    """
    y, th = x[1], x[2]
    v, delta, a_f, a_r = u[0], u[1], u[2], u[3]
    e = 1 - c * y
    ds = v * ca.cos(th + a_r) / e
    dy = v * ca.sin(th + a_r)
    dth = v * ca.cos(a_r) * ((ca.tan(delta + a_f) - ca.tan(a_r)) / p.L - c * ca.cos(th + a_r) / (ca.cos(a_r) * e))
    return ca.vertcat(ds, dy, dth)


def cog_speed(p: RoverParams, v: Sym, psidot: Sym, beta: Sym) -> Sym:
    """Speed ``u`` of the centre of mass from the speed ``v`` of B (rigid body: B is ``b`` behind it)."""
    disc = ca.fmax(v**2 - (p.b * psidot * ca.cos(beta)) ** 2, 0.0)
    return ca.fmax(p.b * psidot * ca.sin(beta) + ca.sqrt(disc), p.v_eps)


def sideslip_angles(p: RoverParams, u: Sym, psidot: Sym, beta: Sym, delta: Sym) -> tuple[Sym, Sym]:
    """Front and rear sideslip angles from the CoM speed, yaw rate and global sideslip."""
    lon = u * ca.cos(beta)
    a_f = ca.atan2(u * ca.sin(beta) + p.a * psidot, lon) - delta
    a_r = ca.atan2(u * ca.sin(beta) - p.b * psidot, lon)
    return a_f, a_r


def yaw_dyn(p: RoverParams, x: Sym, delta: Sym, v: Sym, cf: Sym, cr: Sym) -> tuple[Sym, Sym, Sym]:
    """Bicycle yaw dynamics with linear tyres ``F = -C alpha``: ``d/dt (psidot, beta)`` and the sideslip angles."""
    psidot, beta = x[0], x[1]
    u = cog_speed(p, v, psidot, beta)
    a_f, a_r = sideslip_angles(p, u, psidot, beta, delta)
    psi_dd = (-p.a * cf * a_f * ca.cos(delta) + p.b * cr * a_r) / p.Iz
    beta_d = -(cf * a_f * ca.cos(beta - delta) + cr * a_r * ca.cos(beta)) / (p.m * u) - psidot
    return ca.vertcat(psi_dd, beta_d), a_f, a_r


def yaw_linear(p: RoverParams, u: Sym, cf: Sym, cr: Sym) -> tuple[Sym, Sym]:
    """The small-angle yaw model ``d/dt (psidot, beta) = A2 (psidot, beta) + B2 delta``."""
    a, b, m, iz = p.a, p.b, p.m, p.Iz
    a2 = ca.vertcat(
        ca.horzcat(-(a**2 * cf + b**2 * cr) / (u * iz), (b * cr - a * cf) / iz),
        ca.horzcat((b * cr - a * cf) / (m * u**2) - 1, -(cf + cr) / (m * u)),
    )
    b2 = ca.vertcat(a * cf / iz, cf / (m * u))
    return a2, b2


def roll_dyn(p: RoverParams, x: Sym, a_lat: Sym, psidot: Sym) -> Sym:
    """Roll of the suspended mass about the roll centre: ``d/dt (phi, phidot)``.

    ``a_lat`` is the roll centre's lateral (leftward) acceleration; the body feels it as a pseudo-force
    to the right, leans, and the suspension (``kr``, ``br``) holds it.
    """
    phi, phid = x[0], x[1]
    ms, h = p.m_s, p.h
    torque = (
        ms * G * h * ca.sin(phi)
        + ms * h * a_lat * ca.cos(phi)
        + ms * h**2 * psidot**2 * ca.sin(phi) * ca.cos(phi)
        - p.kr * phi
        - p.br * phid
    )
    return ca.vertcat(phid, torque / p.J)


def llt(p: RoverParams, phi: Sym, phid: Sym, phidd: Sym, a_lat: Sym) -> Sym:
    """Lateral load transfer from the roll state and the lateral acceleration.

    Moment balance about the ground line under the track centre (the tyre forces act on it, so only the
    normal forces, gravity and the inertia of the two masses have a moment): the suspended mass leans
    by ``phi`` about the roll centre, the unsprung mass moves with the ground frame.
    """
    ms, h = p.m_s, p.h
    s, c = ca.sin(phi), ca.cos(phi)
    zdd = -h * (phidd * s + phid**2 * c)  # vertical acceleration of the suspended CoM from the roll motion
    ydd = -h * (phidd * c - phid**2 * s)  # lateral one, relative to the roll centre
    z_g = p.h_rc + h * c
    diff = (2 / p.d) * (
        ms * G * h * s + ms * h * s * zdd + ms * z_g * (a_lat + ydd) + p.m_u * p.z_u * a_lat - p.Ix * phidd
    )
    total = p.m * G + ms * zdd
    return diff / total


# --- the three-step observer -------------------------------------------------------------------------

#: Memory layout of each observer step (names of the entries, in order).
STEP1 = ("y_hat", "th_hat", "alpha_F1", "alpha_R1")
STEP2 = ("psidot1", "beta1", "omega_prev", "beta_k_prev", "C_F", "C_R")
STEP3 = ("psidot2", "beta2")


def observer_step(
    p: RoverParams, y: Sym, th: Sym, c: Sym, v: Sym, omega: Sym, delta: Sym, m1: Sym, m2: Sym, m3: Sym, started: Sym
) -> dict[str, Sym]:
    """One period of the mixed observer. Returns the next memories and the estimates.

    1. The kinematic model's ``(y, th)`` equations are the observation model; its inputs (the sideslip
       angles) are chosen so that its state converges to the measured ``(y, th)``: the rear one by a
       PI law on the lateral error (second-order error dynamics, ``k_y`` and ``k_alpha``), the front
       one by inverting the angular equation with the gyro's yaw rate.
    2. The yaw model's state ``(psidot, beta)`` converges to the gyro's yaw rate and the kinematic
       sideslip; the inputs that make it do so are the cornering stiffnesses, adapted slowly and frozen
       when the robot is not turning (they are not observable then).
    3. A Luenberger observer on the linear yaw model with those stiffnesses refines the global
       sideslip (prediction by implicit Euler, which stays stable however stiff the model gets at low
       speed, then correction with rates ``lambda``), and the front and rear sideslip angles follow.
    """
    ts, L = p.Ts, p.L
    vs = ca.fmax(v, p.v_eps)
    first = 1 - started
    y_hat = ca.if_else(first, y, m1[0])
    th_hat = ca.if_else(first, th, m1[1])
    a_f1, a_r1 = m1[2], m1[3]
    # step 1, lateral equation: a PI law on the observation error sets the rear sideslip (the fixes
    # are too noisy at 10 Hz to be differenced); angular equation: exact inversion with the gyro rate
    e_y = y - y_hat
    a_r1n = sat(a_r1 + ts * p.k_alpha * e_y / vs, -0.5, 0.5)
    y_next = y_hat + ts * (v * ca.sin(th_hat + a_r1n) + p.k_y * e_y)
    th_dot = omega - c * v * ca.cos(th + a_r1n) / (1 - c * y) - p.k_theta * (th_hat - th)
    e_hat = 1 - c * y_hat
    steer = ca.tan(a_r1n) + L * th_dot / (vs * ca.cos(a_r1n)) + L * c * ca.cos(th_hat + a_r1n) / (ca.cos(a_r1n) * e_hat)
    a_f_raw = sat(ca.atan(steer) - delta, -0.5, 0.5)
    a_f1n = a_f1 + p.alpha_filter * (a_f_raw - a_f1)
    m1n = ca.vertcat(y_next, th_hat + ts * th_dot, a_f1n, a_r1n)
    beta_k = ca.atan((p.b * ca.tan(a_f1n + delta) + p.a * ca.tan(a_r1n)) / L)

    # step 2: cornering stiffnesses from the yaw model
    x1 = ca.vertcat(ca.if_else(first, omega, m2[0]), ca.if_else(first, beta_k, m2[1]))
    ref = ca.vertcat(omega, beta_k)
    ref_prev = ca.vertcat(ca.if_else(first, omega, m2[2]), ca.if_else(first, beta_k, m2[3]))
    ref_dot = (ref - ref_prev) / ts
    e1 = x1 - ref
    rhs = ref_dot - ca.vertcat(p.k_psi * e1[0], p.k_beta * e1[1]) - ca.vertcat(0, -x1[0])
    b00 = -p.a * a_f1n * ca.cos(delta) / p.Iz
    b01 = p.b * a_r1n / p.Iz
    b10 = -a_f1n * ca.cos(beta_k - delta) / (p.m * vs)
    b11 = -a_r1n * ca.cos(beta_k) / (p.m * vs)
    det = b00 * b11 - b01 * b10
    turning = (
        (ca.fabs(omega) > p.freeze_yaw_rate)
        * (ca.fabs(a_f1n) > p.freeze_alpha)
        * (ca.fabs(a_r1n) > p.freeze_alpha)
        * (v > p.v_eps)
        * started
        * (ca.fabs(det) > 1e-12)
    )
    det_s = ca.if_else(turning, det, 1.0)
    u_f = (b11 * rhs[0] - b01 * rhs[1]) / det_s
    u_r = (-b10 * rhs[0] + b00 * rhs[1]) / det_s
    cf_old, cr_old = m2[4], m2[5]
    cf = ca.if_else(turning, cf_old + p.c_gain * (sat(u_f, p.C_min, p.C_max) - cf_old), cf_old)
    cr = ca.if_else(turning, cr_old + p.c_gain * (sat(u_r, p.C_min, p.C_max) - cr_old), cr_old)
    x1n = ca.if_else(turning, x1 + ts * (ref_dot - ca.vertcat(p.k_psi * e1[0], p.k_beta * e1[1])), ref)
    m2n = ca.vertcat(x1n, omega, beta_k, cf, cr)

    # step 3: refined sideslip from the linear yaw model with the adapted stiffnesses
    x2 = ca.vertcat(ca.if_else(first, omega, m3[0]), ca.if_else(first, beta_k, m3[1]))
    # prediction by the linear yaw model, implicit Euler (its poles reach -(C_F + C_R) / (m u), far
    # beyond 1 / Ts at low speed), then the correction towards the measured yaw rate and kinematic sideslip
    a2, b2 = yaw_linear(p, vs, cf, cr)
    m00, m01, m10, m11 = 1 - ts * a2[0, 0], -ts * a2[0, 1], -ts * a2[1, 0], 1 - ts * a2[1, 1]
    r0, r1 = x2[0] + ts * b2[0] * delta, x2[1] + ts * b2[1] * delta
    det2 = m00 * m11 - m01 * m10
    pred = ca.vertcat((m11 * r0 - m01 * r1) / det2, (-m10 * r0 + m00 * r1) / det2)
    x2n = pred + ts * ca.vertcat(p.lambda_psi * (omega - pred[0]), p.lambda_beta * (beta_k - pred[1]))
    beta2 = x2n[1]
    u = cog_speed(p, v, x2n[0], beta2)
    a_f, a_r = sideslip_angles(p, u, x2n[0], beta2, delta)
    return {
        "m1": m1n,
        "m2": m2n,
        "m3": x2n,
        "alpha": ca.vertcat(a_f, a_r),
        "beta": beta2,
        "beta_dot": (beta2 - x2[1]) / ts,
        "C": ca.vertcat(cf, cr),
        "beta_k": beta_k,
        "turning": turning,
    }


# --- steering law ------------------------------------------------------------------------------------


def steer_full(p: RoverParams, y: Sym, th: Sym, c: Sym, a_f: Sym, a_r: Sym) -> Sym:
    """Steering angle of the exact linearisation with sliding: ``y'' + Kd y' + Kp y = 0`` in ``s``."""
    th2 = th + a_r
    e = ca.fmax(1 - c * y, 0.1)
    f = -p.Kp * y - p.Kd * e * ca.tan(th2) + c * e * ca.tan(th2) ** 2
    inner = c * ca.cos(th2) / e + f * ca.cos(th2) ** 3 / e**2
    return ca.atan(ca.tan(a_r) + p.L / ca.cos(a_r) * inner) - a_f


def steer_law(
    p: RoverParams, y: Sym, th: Sym, c: Sym, c_ahead: Sym, a_f: Sym, a_r: Sym, delta_m: Sym
) -> tuple[Sym, Sym]:
    """Steering command and the next state of the actuator model.

    The command splits into a trajectory part ``atan(L c)`` (what the path needs with no error and no
    sliding) and the deviation part (the rest of :func:`steer_full`). The trajectory part is replaced
    by its predictive version: a one-base-function PFC on a first-order model of the actuator that
    makes the model's output, ``H`` later, meet the angle of the coming curvature (``c_ahead``, the
    curvature ``v steer_lookahead`` ahead) along a geometric reference.
    """
    dev = steer_full(p, y, th, c, a_f, a_r) - ca.atan(p.L * c)
    a = float(np.exp(-p.Ts / p.tau))
    n = p.horizon_steps
    target = ca.atan(p.L * c_ahead)
    pred = delta_m + (1 - p.gamma_steer**n) * (target - delta_m) / (1 - a**n)
    pred = sat(pred, -1.5 * p.delta_max, 1.5 * p.delta_max)
    cmd = clip(pred + dev, -p.delta_max, p.delta_max)
    return cmd, a * delta_m + (1 - a) * pred


# --- speed limit from the roll model -----------------------------------------------------------------


class RollPrediction:
    """The linear roll model ``d/dt (phi, phidot) = A x + B w`` (``w = v^2``) discretised for the PFC.

    ``A`` has constant coefficients; ``B = (0, b21)`` scales with the steering, so the horizon's
    responses are precomputed once per unit ``b21``.
    """

    def __init__(self, p: RoverParams):
        self.p = p
        a = np.array([[0.0, 1.0], [(p.m_s * G * p.h - p.kr) / p.J, -p.br / p.J]])
        self.ad, bd = zoh(a, np.array([[0.0], [1.0]]), p.Ts)
        self.bd = bd[:, 0]
        n = p.horizon_steps
        powers = [np.linalg.matrix_power(self.ad, i) for i in range(n + 1)]
        self.free = np.array([powers[i][0] for i in range(1, n + 1)])  # phi[n+i] from the state
        self.forced = np.array([sum(powers[k][0] @ self.bd for k in range(i)) for i in range(1, n + 1)])

    def b21(self, beta: Sym, kappa: Sym) -> Sym:
        """Input gain of ``w = v^2``; ``kappa = delta + alpha_F - alpha_R`` is ``L`` times the yaw per metre."""
        p = self.p
        return p.m_s * p.h * ca.cos(beta) * kappa / (p.L * p.J)

    def vmax(self, xl: Sym, phi_nl: Sym, beta: Sym, kappa: Sym, llt_limit: Sym) -> Sym:
        """Largest speed whose predicted roll meets the LLT limit's roll at the end of the horizon."""
        p = self.p
        n = p.horizon_steps
        phi_t = ca.sign(kappa) * llt_limit / p.llt_per_roll
        mismatch = phi_nl - xl[0]
        num, den = 0.0, float(np.sum(self.forced**2))
        for i in range(1, n + 1):
            ref = phi_t - p.gamma**i * (phi_t - phi_nl)
            free = self.free[i - 1, 0] * xl[0] + self.free[i - 1, 1] * xl[1]
            num += self.forced[i - 1] * (ref - mismatch - free)
        b21 = self.b21(beta, kappa)
        neutral = ca.fabs(kappa) < p.neutral
        w = num / (ca.if_else(neutral, 1.0, b21) * den)
        v = sat(ca.sqrt(ca.fmax(w, p.v_min**2)), p.v_min, p.v_cap)
        return ca.if_else(neutral, p.v_cap, v)

    def propagate(self, xl: Sym, beta: Sym, kappa: Sym, w: Sym) -> Sym:
        return ca.mtimes(ca.DM(self.ad), xl) + ca.DM(self.bd) * self.b21(beta, kappa) * w


def roll_integrate(p: RoverParams, x: Sym, a_lat: Sym, psidot: Sym) -> Sym:
    """The roll model over one controller period (semi-implicit Euler substeps)."""
    h = p.Ts / p.roll_substeps
    for _ in range(p.roll_substeps):
        acc = roll_dyn(p, x, a_lat, psidot)[1]
        rate = x[1] + h * acc
        x = ca.vertcat(x[0] + h * rate, rate)
    return x
