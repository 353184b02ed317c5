"""Six-track kinematics, system Jacobian with slip, and the unified control law (paper sections 2-5).

Frames: body B (x forward, y left, z up). The paper's base-link frame C0 is B
rotated by pi/2 about x, so that the joint axes z0 point to the robot's left:
``p_B = R0B p_0`` with ``R0B = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]``. A positive
joint angle therefore turns a forward-pointing cantilever downwards.
"""

from __future__ import annotations

import casadi as ca

from models.common.linalg import Sym, cholesky_solve, clip, rot_rpy, skew, tridiag_eig_min
from models.sixtrack.params import N_LEGS, SixTrackParams

R0B = ca.DM([[1, 0, 0], [0, 0, 1], [0, -1, 0]])
N_ACTIVE = 2 + N_LEGS  # vr, vl, six flipper rates
N_U = 2 + 2 * N_LEGS  # vr, vl, (cantilever, flipper) rates per leg


def leg_end_point(p: SixTrackParams, leg: int, th1: ca.SX, th2: ca.SX) -> ca.SX:
    """Origin of wing-wheel frame C3 of ``leg`` (1..6) in the body frame (paper eq. 3-5)."""
    q12 = th1 + th2 + p.delta
    local = ca.vertcat(
        p.L * ca.cos(th1) + p.T / 2 * ca.cos(q12),
        p.L * ca.sin(th1) + p.T / 2 * ca.sin(q12),
        p.lateral_sign(leg) * p.D,
    )
    return ca.DM(p.mounts[leg - 1]) + ca.mtimes(R0B, local)


def end_points(p: SixTrackParams, theta: ca.SX) -> ca.SX:
    """Stacked end points (18) of ``theta = [th11, th12, ..., th61, th62]``."""
    return ca.vertcat(*(leg_end_point(p, i + 1, theta[2 * i], theta[2 * i + 1]) for i in range(N_LEGS)))


def leg_jacobians(p: SixTrackParams, theta: ca.SX) -> ca.SX:
    """The six 3x2 leg Jacobians d p_i / d (th_i1, th_i2), stacked into 18x2."""
    blocks = []
    for i in range(N_LEGS):
        q = theta[2 * i : 2 * i + 2]
        blocks.append(ca.jacobian(leg_end_point(p, i + 1, q[0], q[1]), q))
    return ca.vertcat(*blocks)


def slip_ratios(p: SixTrackParams, v: Sym) -> ca.SX:
    """Slip ratios ``[rho_r, rho_l]`` of the skid-steer law for track speeds ``v = [vr, vl]``.

    ``|rho| = min(rho_max, |(vr - vl) / (vr + vl)|^n)``, positive on the faster
    (outer) track and negative on the inner one, the sign flipped by
    ``sgn(vr vl)`` when the tracks counter-rotate; zero when ``vr == vl``.
    """
    vr, vl = v[0], v[1]
    ratio = ca.fabs(vr - vl) / ca.fmax(ca.fabs(vr + vl), p.v_eps)
    mag = ca.fmin(p.rho_max, ca.power(ratio, p.slip_n))
    side = ca.sign(vr * vl) * ca.sign(ca.fabs(vr) - ca.fabs(vl))
    return ca.vertcat(side * mag, -side * mag)


def jac_system(p: SixTrackParams, theta: ca.SX, rpy: ca.SX, rho: ca.SX) -> ca.SX:
    """World-frame end-point velocities per unit ``u = [vr, vl, th11', th12', ..., th62']`` (18x14).

    The body moves along its own x axis at ``Vc = (vr(1-rho_r) + vl(1-rho_l))/2``
    and yaws about its own z axis at ``(vr(1-rho_r) - vl(1-rho_l))/B`` (paper eq.
    31-33 written in the body frame, so slopes tilt the motion with the body).
    """
    rot = rot_rpy(rpy)
    ex = ca.DM([1, 0, 0])
    ez = ca.DM([0, 0, 1])
    pts = end_points(p, theta)
    jl = leg_jacobians(p, theta)
    rows = []
    for i in range(N_LEGS):
        pi = pts[3 * i : 3 * i + 3]
        turn = ca.mtimes(skew(ez), pi) / p.B
        col_r = ca.mtimes(rot, ex / 2 + turn) * (1 - rho[0])
        col_l = ca.mtimes(rot, ex / 2 - turn) * (1 - rho[1])
        legs = [ca.SX.zeros(3, 2) for _ in range(N_LEGS)]
        legs[i] = ca.mtimes(rot, jl[3 * i : 3 * i + 3, :])
        rows.append(ca.horzcat(col_r, col_l, *legs))
    return ca.vertcat(*rows)


def split(jac: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Active columns (vr, vl, flipper rates) and passive columns (cantilever rates)."""
    active = [0, 1, *(3 + 2 * i for i in range(N_LEGS))]
    passive = [2 + 2 * i for i in range(N_LEGS)]
    return jac[:, active], jac[:, passive]


def sigma_min(p: SixTrackParams, jt: ca.SX) -> ca.SX:
    """Estimated smallest singular value of ``jt``: sqrt of lambda_min(jt' jt) (no LAPACK on the target)."""
    lam = tridiag_eig_min(ca.mtimes(jt.T, jt), p.sigma_bisections, p.sigma_newton)
    return ca.sqrt(ca.fmax(0, lam))


def damping(sig: Sym, eps: Sym | float, lambda_max: Sym | float) -> ca.SX:
    """Adaptive damping eta^2: zero outside the singular region, growing to lambda_max^2 at sigma = 0."""
    return ca.if_else(sig >= eps, 0, (1 - (sig / eps) ** 2) * lambda_max**2)


def dls_solve(jt: ca.SX, eta2: ca.SX, rhs: ca.SX) -> ca.SX:
    """``(jt' jt + eta2 I)^-1 jt' rhs``: equal to ``jt' (jt jt' + eta2 I)^-1 rhs`` for eta2 > 0,
    and the least-squares (Moore-Penrose) solution for eta2 = 0 and full column rank."""
    gram = ca.mtimes(jt.T, jt) + eta2 * ca.SX.eye(jt.shape[1])
    return cholesky_solve(gram, ca.mtimes(jt.T, rhs))


def track_ground_speeds(p: SixTrackParams, rpy: Sym, vel: Sym, omega_z: Sym) -> ca.SX:
    """Ground speeds ``[right, left]`` of the two track lines: forward speed +- yaw rate * B / 2."""
    fwd = ca.mtimes(rot_rpy(rpy).T, vel)[0]
    return ca.vertcat(fwd + omega_z * p.B / 2, fwd - omega_z * p.B / 2)


def traction_limit(p: SixTrackParams, u: ca.SX, ground: ca.SX, belt: Sym, dt: Sym, gain: Sym) -> ca.SX:
    """Scale both belt speeds (keeping their ratio, so the turn) so that neither belt runs more than
    ``belt_slip_max`` faster than its track's ground speed; the flipper rates are left alone.

    Friction saturates once the slip exceeds a few centimetres per second, so a
    belt spinning faster only wears the track and the ground: this keeps the
    traction and drops the slip. ``gain`` blends it in (1 on, 0 off).

    The limit is on the belt, not on its command: a belt follows its command with the drive's lag
    ``belt_lag``, so a command capped at the allowed speed leaves the belt, which accelerates the
    machine, barely ahead of the ground (from rest, about 1 m/s^2 where friction allows ten). A belt
    ``belt`` short of its allowed speed is commanded past it, by as much as brings it there in one
    step ``dt`` of the lag; a belt already there is commanded to it.
    """
    reach = 1 - ca.exp(-dt / p.belt_lag)  # the share of the gap to its command a belt closes in dt
    over = []
    for k in range(2):
        allowed = ca.fabs(ground[k]) + p.belt_slip_max
        lead = ca.fabs(belt[k]) + (allowed - ca.fabs(belt[k])) / reach
        over.append(ca.fabs(u[k]) / ca.fmax(allowed, lead))
    ratio = ca.fmax(over[0], over[1])
    scale = 1 / ca.fmax(1, 1 + gain * (ratio - 1))
    return ca.vertcat(u[0] * scale, u[1] * scale, u[2:])


def measured_slip(p: SixTrackParams, rpy: Sym, vel: Sym, omega_z: Sym, belt: Sym, rho_f: Sym) -> ca.SX:
    """Slip ratios ``[rho_r, rho_l]`` measured from the motion, smoothed by a first-order filter.

    Each track's ground speed is the body's forward speed plus or minus the yaw
    rate times half the gauge; its slip is ``1 - ground / belt``. A belt slower
    than ``v_eps`` gives no measurement: the slip law's prediction for the belt
    speeds stands in. The result is clipped to ``rho_max`` and filtered with
    gain ``slip_alpha`` from the previous estimate ``rho_f``.
    """
    ground = track_ground_speeds(p, rpy, vel, omega_z)
    law = slip_ratios(p, belt)
    raw = []
    for k in range(2):
        meas = 1 - ground[k] / ca.if_else(ca.fabs(belt[k]) > p.v_eps, belt[k], 1)
        raw.append(ca.fmin(p.rho_max, ca.fmax(-p.rho_max, ca.if_else(ca.fabs(belt[k]) > p.v_eps, meas, law[k]))))
    return rho_f + p.slip_alpha * (ca.vertcat(*raw) - rho_f)


def saturate(p: SixTrackParams, u: ca.SX) -> ca.SX:
    """Keep belt speeds and flipper rates within their limits: the whole command scaled by the faster
    belt's excess (the direction of ``u``, so the turn and the end points' heading, kept), then each
    flipper rate clipped on its own.

    The belts do not slow down for a flipper at its limit here: the controller's pace does that
    (:func:`models.sixtrack.pace`), as far as the flipper's error grows. Scaling the whole command by the fastest
    flipper's excess slowed the belts at every step edge to a third or a half of their speed, well
    below what the errors asked (on the short step at 0.8 m/s it cost 0.5 s of 24.9). The division
    can round the larger belt an ulp past its limit, so each entry is then clipped too (a clip that
    passes NaN through, for the step's finite check to see it).
    """
    ratio = ca.fmax(ca.fabs(u[0]), ca.fabs(u[1])) / p.v_track_max
    scaled = u / ca.fmax(1, ratio)
    limits = [p.v_track_max] * 2 + [p.flipper_rate_max] * (N_ACTIVE - 2)
    return ca.vertcat(*(clip(scaled[k], -lim, lim) for k, lim in enumerate(limits)))


def lateral_steer(p: SixTrackParams, rpy: Sym, vel: Sym, err: Sym, rel: Sym) -> ca.SX:
    """End-point velocities (18) of the yaw rate that steers a lateral offset back onto the plan.

    A skid-steered body cannot move sideways, and a uniform lateral error of all
    end points has no yaw component in the least-squares solution, so on its own
    the law corrects it only while the heading happens to point at the plan. This
    adds the yaw rate ``K_lat * v * e_lat`` (``v`` the forward speed, ``e_lat`` the
    mean error along the body's horizontal left axis), a path-following term in the
    manner of Samson's law, as the end-point velocities it implies about the CoM
    (``rel`` the end points relative to the CoM, world frame).

    The error feedback turns the heading back at about ``K`` times its error, so
    the term holds the machine at an approach angle near ``K_lat v e_lat / K``;
    far off the plan that would be a right angle (a turn on the spot that only
    scrubs the tracks), so the rate saturates smoothly to keep the approach angle
    under ``approach_max``: ``K a tanh(K_lat v e_lat / (K a))``, the same law
    near the plan.
    """
    rot = rot_rpy(rpy)
    x_b = rot[:, 0]
    x_h = ca.vertcat(x_b[0], x_b[1], 0) / ca.fmax(1e-6, ca.sqrt(x_b[0] ** 2 + x_b[1] ** 2))
    y_h = ca.vertcat(-x_h[1], x_h[0], 0)
    e_lat = sum(ca.dot(err[3 * i : 3 * i + 3], y_h) for i in range(N_LEGS)) / N_LEGS
    bound = p.K * p.approach_max
    w = bound * ca.tanh(p.K_lat * ca.dot(vel, x_h) * e_lat / bound)
    return ca.vertcat(*(w * ca.vertcat(-rel[3 * i + 1], rel[3 * i], 0) for i in range(N_LEGS)))


def mean_point(points: Sym) -> Sym:
    """The mean of the six 3-vectors stacked in ``points`` (18): of end points, or of their errors."""
    return sum((points[3 * i : 3 * i + 3] for i in range(N_LEGS)), ca.SX.zeros(3)) / N_LEGS


def clip_offset(p: SixTrackParams, err: Sym) -> ca.SX:
    """The end-point errors (18) with their mean, the machine's offset from its plan, clipped to
    ``offset_max`` in length; the rest, its shape against the plan's, is kept.

    Far off the plan (the s-curve starts 2 m off it) the full offset times ``K`` asks for
    several metres per second sideways, which a skid-steered body cannot give; saturating the
    command as a whole then turns whatever that demand happens to project on, hard, and the
    belts slip. Clipped, the offset is taken back along the approach the lateral steering sets.
    """
    mean = mean_point(err)
    norm = ca.norm_2(mean)
    shrink = (1 - p.offset_max / ca.fmax(norm, p.offset_max)) * mean
    return err - ca.repmat(shrink, N_LEGS, 1)


def clip_belt_turn(p: SixTrackParams, u: ca.SX) -> ca.SX:
    """The feedback's command ``u`` with the turn its belts ask for, half their difference,
    saturated smoothly at ``turn_fb_max * B / 2`` (the ideal differential drive's turn rate
    ``turn_fb_max``); their mean and the flipper rates are kept.

    A skid-steered machine turns only as fast as its tracks can scrub sideways: well above the
    plan's own turn rates, a larger belt difference buys little more turn and mostly slips the
    belts. The heading feedback and the lateral steering together ask at most this much turn on
    top of the plan's feed-forward.
    """
    half = (u[0] - u[1]) / 2
    bound = p.turn_fb_max * p.B / 2
    extra = bound * ca.tanh(half / bound) - half
    return ca.vertcat(u[0] + extra, u[1] - extra, u[2:])


def inclination_limits(p: SixTrackParams, u: ca.SX, theta: Sym) -> ca.SX:
    """Keep every track's inclination ``q = th_i1 + th_i2 + delta`` inside ``[incl_min, incl_max]``.

    A velocity damper: the flipper rate towards a bound is at most ``incl_gain``
    times the distance left to it, so the track slows down as it approaches the
    bound and is driven back once past it. Without it the least-squares law can
    walk a track into a pose (pointing straight down, or backwards) from which
    its end point's error is no longer in the flipper's reach.
    """
    rates = []
    for i in range(N_LEGS):
        q = theta[2 * i] + theta[2 * i + 1] + p.delta
        hi = p.incl_gain * (p.incl_max - q)
        lo = p.incl_gain * (p.incl_min - q)
        rates.append(ca.fmin(hi, ca.fmax(lo, u[2 + i])))
    return ca.vertcat(u[0], u[1], *rates)
