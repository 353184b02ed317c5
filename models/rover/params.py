"""Load and validate the rover parameters (``params.toml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from models.common.params import ParamError, fraction, integer, num, open_fraction, read_toml, reject_unknown

PARAMS_FILE = Path(__file__).with_name("params.toml")
G = 9.81
#: Sections of ``params.toml`` read by someone else: ``[sim]`` by the simulated vehicle (``sim/rover``).
OTHER_SECTIONS = ("sim",)


@dataclass(frozen=True)
class RoverParams:
    """Geometry, masses, roll suspension, steering actuator, controller and observer constants (SI)."""

    m_s: float
    m_u: float
    z_u: float
    Ix: float
    Iz: float
    a: float
    b: float
    d: float
    h: float
    h_rc: float
    kr: float
    br: float
    delta_max: float
    tau: float
    delay: float
    Ts: float
    Kp: float
    Kd: float
    v_eps: float
    k_y: float
    k_alpha: float
    k_theta: float
    alpha_filter: float
    k_psi: float
    k_beta: float
    c_gain: float
    C_init: float
    C_min: float
    C_max: float
    freeze_yaw_rate: float
    freeze_alpha: float
    lambda_psi: float
    lambda_beta: float
    H: float
    steer_lookahead: float
    brake_decel: float
    gamma: float
    gamma_steer: float
    neutral: float
    v_min: float
    v_cap: float
    roll_substeps: int

    @property
    def L(self) -> float:
        """Wheelbase."""
        return self.a + self.b

    @property
    def m(self) -> float:
        """Total mass (the yaw model's)."""
        return self.m_s + self.m_u

    @property
    def J(self) -> float:
        """Roll inertia of the suspended mass about the roll axis, Ix + m_s h^2."""
        return self.Ix + self.m_s * self.h**2

    def preview_m(self, v: float) -> float:
        """How far ahead the speed limit looks at the path: the horizon plus the braking distance."""
        v = max(v, 0.0)
        return v * self.H + v**2 / (2 * self.brake_decel)

    @property
    def horizon_steps(self) -> int:
        """H in controller periods."""
        return max(1, round(self.H / self.Ts))

    @property
    def llt_per_roll(self) -> float:
        """Steady-state LLT per radian of roll: the lateral force's moment and the body's lean.

        In a steady turn the roll is ``m_s h a_lat / (kr - m_s g h)`` and the moment balance about
        the ground gives ``LLT = 2 (m_s g h phi + (m_s (h_rc + h) + m_u z_u) a_lat) / (d m g)``.
        """
        a_per_phi = (self.kr - self.m_s * G * self.h) / (self.m_s * self.h)
        moment = self.m_s * G * self.h + (self.m_s * (self.h_rc + self.h) + self.m_u * self.z_u) * a_per_phi
        return 2.0 * moment / (self.d * self.m * G)


def load_params(path: Path = PARAMS_FILE) -> RoverParams:
    """Read ``params.toml``; every problem is reported with its section and key."""
    t = read_toml(path)
    v, s, c, o, f = "vehicle", "steering", "control", "observer", "pfc"
    p = RoverParams(
        m_s=num(t, v, "mass_suspended_kg", positive=True),
        m_u=num(t, v, "mass_unsprung_kg", positive=True),
        z_u=num(t, v, "unsprung_height_m", positive=True),
        Ix=num(t, v, "Ix_kgm2", positive=True),
        Iz=num(t, v, "Iz_kgm2", positive=True),
        a=num(t, v, "a_m", positive=True),
        b=num(t, v, "b_m", positive=True),
        d=num(t, v, "d_m", positive=True),
        h=num(t, v, "h_m", positive=True),
        h_rc=num(t, v, "roll_centre_height_m", positive=True),
        kr=num(t, v, "kr_Nm_per_rad", positive=True),
        br=num(t, v, "br_Nms_per_rad", positive=True),
        delta_max=num(t, s, "delta_max_rad", positive=True),
        tau=num(t, s, "tau_s", positive=True),
        delay=num(t, s, "delay_s"),
        Ts=num(t, c, "Ts_s", positive=True),
        Kp=num(t, c, "Kp_per_m2", positive=True),
        Kd=num(t, c, "Kd_per_m", positive=True),
        v_eps=num(t, c, "v_eps_mps", positive=True),
        k_y=num(t, o, "k_y", positive=True),
        k_alpha=num(t, o, "k_alpha", positive=True),
        k_theta=num(t, o, "k_theta", positive=True),
        alpha_filter=fraction(t, o, "alpha_filter"),
        k_psi=num(t, o, "k_psi", positive=True),
        k_beta=num(t, o, "k_beta", positive=True),
        c_gain=fraction(t, o, "c_gain"),
        C_init=num(t, o, "C_init_N_per_rad", positive=True),
        C_min=num(t, o, "C_min_N_per_rad", positive=True),
        C_max=num(t, o, "C_max_N_per_rad", positive=True),
        freeze_yaw_rate=num(t, o, "freeze_yaw_rate", positive=True),
        freeze_alpha=num(t, o, "freeze_alpha_rad", positive=True),
        lambda_psi=num(t, o, "lambda_psi", positive=True),
        lambda_beta=num(t, o, "lambda_beta", positive=True),
        H=num(t, f, "horizon_s", positive=True),
        steer_lookahead=num(t, f, "steer_lookahead_s", positive=True),
        brake_decel=num(t, f, "brake_decel_mps2", positive=True),
        gamma=open_fraction(t, f, "gamma"),
        gamma_steer=open_fraction(t, f, "gamma_steer"),
        neutral=num(t, f, "neutral_rad", positive=True),
        v_min=num(t, f, "v_min_mps", positive=True),
        v_cap=num(t, f, "v_cap_mps", positive=True),
        roll_substeps=integer(t, f, "roll_substeps", 1, 100),
    )
    reject_unknown(t, OTHER_SECTIONS)
    _check(p)
    return p


def _check(p: RoverParams) -> None:
    """Relations between parameters that the equations rely on."""
    if p.kr <= p.m_s * G * p.h:
        raise ParamError(
            f"params.toml: [vehicle] kr_Nm_per_rad = {p.kr} must exceed m_s g h = {p.m_s * G * p.h:.1f} "
            "(the body would fall over on its suspension)"
        )
    if not 0.0 < p.delta_max < math.pi / 2:
        raise ParamError(f"params.toml: [steering] delta_max_rad must be in (0, pi/2), got {p.delta_max}")
    if p.delay < 0.0:
        raise ParamError(f"params.toml: [steering] delay_s must be >= 0, got {p.delay}")
    if not p.C_min < p.C_init < p.C_max:
        raise ParamError("params.toml: [observer] need C_min_N_per_rad < C_init_N_per_rad < C_max_N_per_rad")
    if p.k_beta >= p.k_psi:
        raise ParamError("params.toml: [observer] k_beta must be smaller than k_psi (the yaw rate is the reliable one)")
    if p.lambda_beta >= p.k_beta:
        raise ParamError(
            "params.toml: [observer] lambda_beta must be smaller than k_beta (step 3 settles after step 2)"
        )
    for key, rate in (("k_y", p.k_y), ("k_theta", p.k_theta), ("k_psi", p.k_psi), ("lambda_psi", p.lambda_psi)):
        if rate * p.Ts >= 1.0:
            raise ParamError(f"params.toml: [observer] {key} * Ts_s = {rate * p.Ts:.2f} must be < 1 (explicit update)")
    if p.v_min >= p.v_cap:
        raise ParamError("params.toml: [pfc] v_min_mps must be smaller than v_cap_mps")
