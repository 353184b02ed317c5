"""Load and validate the six-track parameters (``params.toml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from models.common.params import ParamError, fraction, integer, num, open_fraction, read_toml, reject_unknown, vec

PARAMS_FILE = Path(__file__).with_name("params.toml")
N_LEGS = 6
#: How far the gauge ``B`` may be from the geometric ``W + 2 D``, relative: room for where the belts'
#: contact actually lies across their width, not for a different robot.
GAUGE_TOL = 0.1


@dataclass(frozen=True)
class SixTrackParams:
    """Geometry, slip law and controller constants of the six-track robot (SI units)."""

    delta: float
    T: float
    W: float
    D: float
    R: float
    r: float
    L: float
    B: float
    mounts: tuple[tuple[float, float, float], ...]
    slip_n: float
    rho_max: float
    v_eps: float
    slip_alpha: float
    belt_slip_max: float
    belt_lag: float
    K: float
    K_lat: float
    approach_max: float
    offset_max: float
    turn_fb_max: float
    eps: float
    lambda_max: float
    sigma_bisections: int
    sigma_newton: int
    passive_alpha: float
    pace_err_free: float
    pace_err_half: float
    pace_com_half: float
    pace_shape: float
    pace_accel: float
    pace_min_share: float
    v_track_max: float
    flipper_rate_max: float
    incl_min: float
    incl_max: float
    incl_gain: float
    body_mass: float
    body_size: tuple[float, float, float]
    cantilever_mass: float
    track_mass: float

    def lateral_sign(self, leg: int) -> int:
        """+1 for the left legs (1, 3, 5), -1 for the right ones: the paper's (-1)^(i+1)."""
        return 1 if leg % 2 == 1 else -1


def load_params(path: Path = PARAMS_FILE) -> SixTrackParams:
    """Read ``params.toml``; every problem is reported with its section and key."""
    table = read_toml(path)
    g = "geometry"
    W = num(table, g, "W_m", positive=True)
    mounts = []
    for i in range(1, N_LEGS + 1):
        m = vec(table, "mounts", f"leg{i}_m", 3)
        side = 1 if i % 2 == 1 else -1
        if abs(m[1] - side * W / 2) > 1e-9:
            raise ParamError(f"params.toml: [mounts] leg{i}_m y = {m[1]} must equal {side * W / 2} (+-W/2)")
        mounts.append((m[0], m[1], m[2]))
    limits = (("sigma_bisections", 60), ("sigma_newton", 10))
    iters = {key: integer(table, "control", key, 0, top) for key, top in limits}
    size = vec(table, "inertia", "body_size_m", 3)
    if min(size) <= 0.0:
        raise ParamError(f"params.toml: [inertia] body_size_m must be three lengths > 0 (the body's box), got {size}")
    incl = (num(table, "limits", "track_incl_min_rad"), num(table, "limits", "track_incl_max_rad"))
    if not incl[0] < 0.0 < incl[1]:
        raise ParamError(f"params.toml: [limits] need track_incl_min_rad < 0 < track_incl_max_rad, got {incl}")
    alpha = fraction(table, "slip", "filter_alpha")
    passive_alpha = fraction(table, "control", "passive_rate_alpha")
    p = SixTrackParams(
        delta=num(table, g, "delta_rad"),
        T=num(table, g, "T_m", positive=True),
        W=W,
        D=num(table, g, "D_m", positive=True),
        R=num(table, g, "R_m", positive=True),
        r=num(table, g, "r_m", positive=True),
        L=num(table, g, "L_m", positive=True),
        B=num(table, g, "B_m", positive=True),
        mounts=tuple(mounts),
        slip_n=num(table, "slip", "n", positive=True),
        rho_max=open_fraction(table, "slip", "rho_max"),  # each belt moves the body by (1 - rho)
        v_eps=num(table, "slip", "v_eps_mps", positive=True),
        slip_alpha=alpha,
        belt_slip_max=num(table, "slip", "belt_slip_max_mps", positive=True),
        belt_lag=num(table, "slip", "belt_lag_s", positive=True),
        K=num(table, "control", "K", positive=True),
        K_lat=num(table, "control", "K_lat"),
        approach_max=num(table, "control", "approach_max_rad", positive=True),
        offset_max=num(table, "control", "offset_max_m", positive=True),
        turn_fb_max=num(table, "control", "turn_fb_max_radps", positive=True),
        eps=num(table, "control", "eps", positive=True),
        lambda_max=num(table, "control", "lambda_max", positive=True),
        sigma_bisections=iters["sigma_bisections"],
        sigma_newton=iters["sigma_newton"],
        passive_alpha=passive_alpha,
        pace_err_free=num(table, "pace", "err_free_m", positive=True),
        pace_err_half=num(table, "pace", "err_half_m", positive=True),
        pace_com_half=num(table, "pace", "com_half_m", positive=True),
        pace_shape=num(table, "pace", "shape", positive=True),
        pace_accel=num(table, "pace", "accel_mps2", positive=True),
        pace_min_share=fraction(table, "pace", "min_share"),
        v_track_max=num(table, "limits", "track_speed_max_mps", positive=True),
        flipper_rate_max=num(table, "limits", "flipper_rate_max_radps", positive=True),
        incl_min=incl[0],
        incl_max=incl[1],
        incl_gain=num(table, "limits", "incl_gain", positive=True),
        body_mass=num(table, "inertia", "body_mass_kg", positive=True),
        body_size=(size[0], size[1], size[2]),
        cantilever_mass=num(table, "inertia", "cantilever_mass_kg", positive=True),
        track_mass=num(table, "inertia", "track_mass_kg", positive=True),
    )
    reject_unknown(table)
    _check(p)
    return p


def _check(p: SixTrackParams) -> None:
    """Relations between parameters that the kinematics and the controller rely on."""
    gauge = p.W + 2 * p.D  # the track planes sit at +-(W/2 + D): the mounts' y plus the leg's lateral offset
    if abs(p.B - gauge) > GAUGE_TOL * gauge:
        raise ParamError(
            f"params.toml: [geometry] B_m = {p.B} must be within {GAUGE_TOL:.0%} of W_m + 2 D_m = {gauge:g} "
            "(the track gauge is the distance between the left and right track planes)"
        )
    if p.K_lat < 0.0:
        raise ParamError(
            f"params.toml: [control] K_lat must be >= 0 (a negative gain steers away from the plan), got {p.K_lat}"
        )
    if p.approach_max >= math.pi / 2:
        raise ParamError(
            "params.toml: [control] approach_max_rad must be below pi/2 (at a right angle to the plan the "
            f"machine no longer advances along it), got {p.approach_max}"
        )
    if p.v_eps >= p.v_track_max:
        raise ParamError(
            "params.toml: [slip] v_eps_mps must be smaller than [limits] track_speed_max_mps "
            "(below v_eps a belt's slip is not measured)"
        )
