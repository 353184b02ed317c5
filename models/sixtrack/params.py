"""Load and validate the six-track parameters (``params.toml``)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

PARAMS_FILE = Path(__file__).with_name("params.toml")
N_LEGS = 6


class ParamError(ValueError):
    """A missing or out-of-range parameter, named by its TOML key."""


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
    K: float
    K_lat: float
    eps: float
    lambda_max: float
    sigma_bisections: int
    sigma_newton: int
    passive_alpha: float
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


def _get(table: dict, section: str, key: str) -> object:
    try:
        return table[section][key]
    except KeyError:
        raise ParamError(f"params.toml: missing [{section}] {key}") from None


def _num(table: dict, section: str, key: str, *, positive: bool = False) -> float:
    v = _get(table, section, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParamError(f"params.toml: [{section}] {key} must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise ParamError(f"params.toml: [{section}] {key} must be > 0, got {v!r}")
    return float(v)


def _vec(table: dict, section: str, key: str, n: int) -> tuple[float, ...]:
    v = _get(table, section, key)
    if (
        not isinstance(v, list)
        or len(v) != n
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    ):
        raise ParamError(f"params.toml: [{section}] {key} must be a list of {n} finite numbers, got {v!r}")
    return tuple(float(x) for x in v)


def load_params(path: Path = PARAMS_FILE) -> SixTrackParams:
    """Read ``params.toml``; every problem is reported with its section and key."""
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path.name}: {exc}") from None
    g = "geometry"
    W = _num(table, g, "W_m", positive=True)
    mounts = []
    for i in range(1, N_LEGS + 1):
        m = _vec(table, "mounts", f"leg{i}_m", 3)
        side = 1 if i % 2 == 1 else -1
        if abs(m[1] - side * W / 2) > 1e-9:
            raise ParamError(f"params.toml: [mounts] leg{i}_m y = {m[1]} must equal {side * W / 2} (+-W/2)")
        mounts.append((m[0], m[1], m[2]))
    iters = {}
    for key, top in (("sigma_bisections", 60), ("sigma_newton", 10)):
        v = _get(table, "control", key)
        if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= top:
            raise ParamError(f"params.toml: [control] {key} must be an integer in 0..{top}, got {v!r}")
        iters[key] = v
    size = _vec(table, "inertia", "body_size_m", 3)
    incl = (_num(table, "limits", "track_incl_min_rad"), _num(table, "limits", "track_incl_max_rad"))
    if not incl[0] < 0.0 < incl[1]:
        raise ParamError(f"params.toml: [limits] need track_incl_min_rad < 0 < track_incl_max_rad, got {incl}")
    alpha = _num(table, "slip", "filter_alpha", positive=True)
    passive_alpha = _num(table, "control", "passive_rate_alpha", positive=True)
    for section, key, value in (("slip", "filter_alpha", alpha), ("control", "passive_rate_alpha", passive_alpha)):
        if value > 1.0:
            raise ParamError(f"params.toml: [{section}] {key} must be in (0, 1], got {value!r}")
    return SixTrackParams(
        delta=_num(table, g, "delta_rad"),
        T=_num(table, g, "T_m", positive=True),
        W=W,
        D=_num(table, g, "D_m", positive=True),
        R=_num(table, g, "R_m", positive=True),
        r=_num(table, g, "r_m", positive=True),
        L=_num(table, g, "L_m", positive=True),
        B=_num(table, g, "B_m", positive=True),
        mounts=tuple(mounts),
        slip_n=_num(table, "slip", "n", positive=True),
        rho_max=_num(table, "slip", "rho_max", positive=True),
        v_eps=_num(table, "slip", "v_eps_mps", positive=True),
        slip_alpha=alpha,
        belt_slip_max=_num(table, "slip", "belt_slip_max_mps", positive=True),
        K=_num(table, "control", "K", positive=True),
        K_lat=_num(table, "control", "K_lat"),
        eps=_num(table, "control", "eps", positive=True),
        lambda_max=_num(table, "control", "lambda_max", positive=True),
        sigma_bisections=iters["sigma_bisections"],
        sigma_newton=iters["sigma_newton"],
        passive_alpha=passive_alpha,
        v_track_max=_num(table, "limits", "track_speed_max_mps", positive=True),
        flipper_rate_max=_num(table, "limits", "flipper_rate_max_radps", positive=True),
        incl_min=incl[0],
        incl_max=incl[1],
        incl_gain=_num(table, "limits", "incl_gain", positive=True),
        body_mass=_num(table, "inertia", "body_mass_kg", positive=True),
        body_size=(size[0], size[1], size[2]),
        cantilever_mass=_num(table, "inertia", "cantilever_mass_kg", positive=True),
        track_mass=_num(table, "inertia", "track_mass_kg", positive=True),
    )
