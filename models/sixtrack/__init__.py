"""Six-track robot: kinematics, slip-aware system Jacobian and the unified traversal controller."""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.common.linalg import Sym, rot_rpy
from models.common.spec import Controller, Inputs, ModelDef, Sampler
from models.sixtrack import kinematics as kin
from models.sixtrack.params import N_LEGS, SixTrackParams, load_params

NAME = "sixtrack"
#: The speed cap ``sd_cap`` that caps nothing [m/s]: the plan's profile then binds alone.
NO_CAP = 1e3


def build(p: SixTrackParams) -> ModelDef:
    """All six-track functions and the ``ctrl`` controller, built from ``p``."""
    theta = ca.SX.sym("theta", 2 * N_LEGS)
    rpy = ca.SX.sym("rpy", 3)
    rho = ca.SX.sym("rho", 2)
    jt = ca.SX.sym("Jt", 3 * N_LEGS, kin.N_ACTIVE)
    eps = ca.SX.sym("eps")
    lam = ca.SX.sym("lambda_max")
    v = ca.SX.sym("v", 2)

    jac = kin.jac_system(p, theta, rpy, rho)
    jt_split, d_split = kin.split(jac)
    sig = kin.sigma_min(p, jt)
    pinv = kin.dls_solve(jt, kin.damping(sig, eps, lam), ca.SX.eye(3 * N_LEGS))

    functions = [
        ca.Function("end_points_body", [theta], [kin.end_points(p, theta)], ["theta"], ["p"]),
        ca.Function("leg_jacobians", [theta], [kin.leg_jacobians(p, theta)], ["theta"], ["J"]),
        ca.Function("slip_ratios", [v], [kin.slip_ratios(p, v)], ["v"], ["rho"]),
        ca.Function("jac_system", [theta, rpy, rho], [jac], ["theta", "rpy", "rho"], ["J"]),
        ca.Function("jac_split", [theta, rpy, rho], [jt_split, d_split], ["theta", "rpy", "rho"], ["Jt", "D"]),
        ca.Function("sigma_min_est", [jt], [sig], ["Jt"], ["s"]),
        ca.Function("dls_pinv", [jt, eps, lam], [pinv], ["Jt", "eps", "lambda_max"], ["Jp"]),
    ]
    return ModelDef(
        name=NAME,
        functions=functions,
        controllers=[_controller(p)],
        doc="six-track robot: unified differential-kinematics traversal controller with slip compensation",
        samplers=_samplers(p, next(f for f in functions if f.name() == "jac_split")),
    )


def _controller(p: SixTrackParams) -> Controller:
    """Control law u~ = J~+ (Pd' - D u_bar + K e) with adaptive damping and measured slip.

    Inputs are what the robot senses (CoM position and velocity from
    localisation, attitude and yaw rate from the IMU, joint angles, passive
    joint rates from the suspension sensors, belt speeds from the track
    encoders) and the planned end points with their velocities. ``slip_gain``
    switches slip compensation: it scales the measured slip fed to the Jacobian
    (the paper's slip-steering model; 0 gives the ideal differential drive) and
    blends in a traction limit on the belts (:func:`kinematics.traction_limit`).

    The passive rates enter the feed-forward ``D u_bar`` low-passed (gain
    ``passive_alpha`` per tick): the suspension's fast motion is largely caused
    by the flippers themselves, and feeding it back raw closes a fast loop
    through the contacts that shakes the machine. A lateral steering term
    (:func:`kinematics.lateral_steer`) turns the body towards the plan when it is
    offset sideways. The feedback is solved on its own (the law is linear in its right-hand side) so
    that the turn it asks of the belts can be bounded (:func:`kinematics.clip_belt_turn`): far off
    the plan, more belt difference mostly slips the tracks. The tracks' inclinations are kept in a band
    (:func:`kinematics.inclination_limits`) and the command saturated (:func:`kinematics.saturate`).

    The controller sets its own pace along the plan. Its memory holds the path coordinate ``s`` and its
    rate; each step it is given the plan at its ``s`` (``pd``, the feed-forward per metre ``pd_s``, the
    desired CoM ``com_d`` and the fastest speed the machine's limits allow there, ``sd_max``) and the
    speed cap ``sd_cap``, and chooses the speed :func:`pace` gives, slower as its errors grow: the
    belts slow down when the flippers lag, so that both errors converge together.
    """
    pos = ca.SX.sym("pos", 3)
    rpy = ca.SX.sym("rpy", 3)
    vel = ca.SX.sym("vel", 3)
    omega_z = ca.SX.sym("omega_z")
    theta = ca.SX.sym("theta", 2 * N_LEGS)
    dtheta_p = ca.SX.sym("dtheta_p", N_LEGS)
    belt = ca.SX.sym("belt", 2)
    pd = ca.SX.sym("pd", 3 * N_LEGS)
    pd_s = ca.SX.sym("pd_s", 3 * N_LEGS)
    com_d = ca.SX.sym("com_d", 3)
    sd_max = ca.SX.sym("sd_max")
    sd_cap = ca.SX.sym("sd_cap")
    dt = ca.SX.sym("dt")
    slip_gain = ca.SX.sym("slip_gain")
    rho_f = ca.SX.sym("rho_f", 2)
    dtheta_f = ca.SX.sym("dtheta_f", N_LEGS)
    path_s = ca.SX.sym("s")
    path_sd = ca.SX.sym("sd")

    rho_next = kin.measured_slip(p, rpy, vel, omega_z, belt, rho_f)
    rho = slip_gain * rho_next
    jt, d = kin.split(kin.jac_system(p, theta, rpy, rho))
    rot = rot_rpy(rpy)
    pts = kin.end_points(p, theta)
    actual = ca.vertcat(*(pos + ca.mtimes(rot, pts[3 * i : 3 * i + 3]) for i in range(N_LEGS)))
    err = pd - actual
    sig = kin.sigma_min(p, jt)
    eta2 = kin.damping(sig, p.eps, p.lambda_max)
    dtheta_next = dtheta_f + p.passive_alpha * (dtheta_p - dtheta_f)
    rel = ca.vertcat(*(ca.mtimes(rot, pts[3 * i : 3 * i + 3]) for i in range(N_LEGS)))
    err_norm = ca.vertcat(*(ca.norm_2(err[3 * i : 3 * i + 3]) for i in range(N_LEGS)))
    sd_next = pace(p, err, rel, rot, com_d - pos, ca.fmin(sd_max, sd_cap), path_sd, dt)
    pd_dot = pd_s * sd_next
    steer = kin.lateral_steer(p, rpy, vel, err, rel)
    parts = kin.dls_solve(
        jt, eta2, ca.horzcat(pd_dot - ca.mtimes(d, dtheta_next), steer + p.K * kin.clip_offset(p, err))
    )
    u = parts[:, 0] + kin.clip_belt_turn(p, parts[:, 1])
    u = kin.saturate(p, kin.inclination_limits(p, u, theta))
    u = kin.traction_limit(p, u, kin.track_ground_speeds(p, rpy, vel, omega_z), belt, dt, slip_gain)
    ins = {
        "pos": pos,
        "rpy": rpy,
        "vel": vel,
        "omega_z": omega_z,
        "theta": theta,
        "dtheta_p": dtheta_p,
        "belt": belt,
        "pd": pd,
        "pd_s": pd_s,
        "com_d": com_d,
        "sd_max": sd_max,
        "sd_cap": sd_cap,
        "dt": dt,
        "slip_gain": slip_gain,
        "rho_f": rho_f,
        "dtheta_f": dtheta_f,
        "s": path_s,
        "sd": path_sd,
    }
    outs = {
        "u": u,
        "rho": rho,
        "sigma_min": sig,
        "eta2": eta2,
        "err_norm": err_norm,
        "rho_f_next": rho_next,
        "dtheta_f_next": dtheta_next,
        "s_next": path_s + sd_next * dt,
        "sd_next": sd_next,
    }
    f = ca.Function("ctrl", list(ins.values()), list(outs.values()), list(ins), list(outs))
    return Controller(
        name="ctrl",
        function=f,
        memory={"rho_f": "rho_f_next", "dtheta_f": "dtheta_f_next", "s": "s_next", "sd": "sd_next"},
        initial={"rho_f": [0.0, 0.0], "dtheta_f": [0.0] * N_LEGS, "s": [0.0], "sd": [0.0]},
        safe_output={"u": 0.0, "rho": 0.0, "sigma_min": 0.0, "eta2": 0.0, "err_norm": 0.0},
        sample=_sampler(p),
    )


def pace(p: SixTrackParams, err: Sym, rel: Sym, rot: Sym, com_err: Sym, sd_top: Sym, sd: Sym, dt: Sym) -> Sym:
    """The speed along the plan for this step: ``sd_top`` (the plan's fastest there, capped), slowed as
    the machine falls behind its plan or its flippers lag (``params.toml`` [pace]), to no less than
    ``pace_min_share`` of it, rising from the last step's ``sd`` at most ``pace_accel``; never
    negative.

    What slows it is what a lower speed can mend: the machine's shape against the plan's, which the
    flippers make, beyond ``err_free`` (the end points' errors less their mean and less the best-fit
    turn about the vertical through the CoM, ``rel`` the end points from the CoM in the world frame),
    and how far the CoM trails its planned place along the heading. A sideways offset and a heading
    error do not: a skid-steered machine steers back onto its plan only while it moves.
    """
    mean = kin.mean_point(err)
    arm = [ca.vertcat(-rel[3 * i + 1], rel[3 * i], 0) for i in range(N_LEGS)]  # z x r: a unit turn's velocity
    arm_mean = kin.mean_point(ca.vertcat(*arm))
    arm = [a - arm_mean for a in arm]
    dev = [err[3 * i : 3 * i + 3] - mean for i in range(N_LEGS)]
    turn = sum(ca.dot(a, d) for a, d in zip(arm, dev, strict=True)) / sum(ca.dot(a, a) for a in arm)
    worst = ca.norm_2(dev[0] - turn * arm[0])
    for i in range(1, N_LEGS):
        worst = ca.fmax(worst, ca.norm_2(dev[i] - turn * arm[i]))
    x_b = rot[:, 0]
    ahead = (com_err[0] * x_b[0] + com_err[1] * x_b[1]) / ca.fmax(1e-6, ca.sqrt(x_b[0] ** 2 + x_b[1] ** 2))
    excess = ca.fmax(worst - p.pace_err_free, 0.0) / p.pace_err_half
    slow = 1.0 + ca.power(excess, p.pace_shape) + ca.power(ca.fmax(ahead, 0.0) / p.pace_com_half, p.pace_shape)
    return ca.fmax(0.0, ca.fmin(sd_top * ca.fmax(1.0 / slow, p.pace_min_share), sd + p.pace_accel * dt))


#: A driving pose: cantilevers forward-down (front, centre) and backward-down (rear), all tracks pointing forward.
NOMINAL_THETA = np.array([0.6, -0.92, 0.6, -0.92, 0.6, -0.8, 0.6, -0.8, 2.54, -2.62, 2.54, -2.62])


def _sampler(p: SixTrackParams) -> Sampler:
    """Draws controller inputs near a driving pose, desired points a few centimetres off the actual ones."""
    theta_sym = ca.SX.sym("theta", 2 * N_LEGS)
    fk = ca.Function("fk", [theta_sym], [kin.end_points(p, theta_sym)])  # built once, called per draw

    def sample(rng: np.random.Generator) -> Inputs:
        theta = NOMINAL_THETA + rng.uniform(-0.3, 0.3, 2 * N_LEGS)
        rpy = rng.uniform(-0.2, 0.2, 3)
        pos = rng.normal(0.0, 0.5, 3)
        rot = np.array(ca.DM(rot_rpy(ca.DM(rpy))))
        actual = (pos + np.array(fk(theta)).reshape(N_LEGS, 3) @ rot.T).ravel()
        belt = rng.uniform(-0.6, 0.6, 2)
        return {
            "pos": pos,
            "rpy": rpy,
            "vel": rot @ np.array([0.9 * belt.mean(), 0.0, 0.0]) + rng.normal(0.0, 0.02, 3),
            "omega_z": 0.8 * (belt[0] - belt[1]) / p.B + rng.normal(0.0, 0.02),
            "theta": theta,
            "dtheta_p": rng.uniform(-0.2, 0.2, N_LEGS),
            "belt": belt,
            "pd": actual + rng.normal(0.0, 0.05, 3 * N_LEGS),
            "pd_s": rng.normal(0.0, 0.4, 3 * N_LEGS),
            "com_d": pos + rng.normal(0.0, 0.05, 3),
            "sd_max": rng.uniform(0.02, 0.8),
            "sd_cap": rng.choice([rng.uniform(0.2, 0.8), NO_CAP]),
            "dt": 0.02,
            "slip_gain": float(rng.integers(0, 2)),
        }

    return sample


def _samplers(p: SixTrackParams, jac_split: ca.Function) -> dict[str, Sampler]:
    """Realistic inputs: controller steps with running memory, Jacobians of real configurations."""
    step = _sampler(p)

    def ctrl(rng: np.random.Generator) -> Inputs:
        return step(rng) | {
            "rho_f": rng.uniform(-0.4, 0.4, 2),
            "dtheta_f": rng.uniform(-0.2, 0.2, N_LEGS),
            "s": rng.uniform(0.0, 50.0),
            "sd": rng.uniform(0.0, 0.8),
        }

    def jt(rng: np.random.Generator) -> np.ndarray:
        theta, rpy, rho = rng.uniform(-np.pi, np.pi, 2 * N_LEGS), rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 2)
        return np.array(jac_split(theta, rpy, rho)[0])

    def sigma(rng: np.random.Generator) -> Inputs:
        return {"Jt": jt(rng)}

    def pinv(rng: np.random.Generator) -> Inputs:
        return {"Jt": jt(rng), "eps": rng.uniform(0.01, 0.6), "lambda_max": rng.uniform(0.01, 0.3)}

    return {"ctrl": ctrl, "sigma_min_est": sigma, "dls_pinv": pinv}


def load() -> ModelDef:
    """Build from ``params.toml`` beside this file."""
    return build(load_params())
