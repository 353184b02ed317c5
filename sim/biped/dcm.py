"""DCM walking planner for a biped whose CoM stays at a constant height.

Frames and points
    World x forward, y left, z up; the robot walks along +x from its start pose.
    A foot's position is the centre of its sole on the ground (z = 0 when standing
    on flat ground); the caller adds the ankle offset.

Footholds (stride convention)
    ``stride`` is the step length: the forward distance from the stance foot to the
    point where the swing foot lands. The right foot swings first. Steps
    ``1 .. steps-1`` each land ``stride`` ahead of the other foot; the last step is a
    closing step that lands beside the other foot, so the robot stops with its feet
    side by side. Footholds sit at ``y = y_mid ± foot_y`` about the midpoint of the
    start feet. With the default gait the right foot lands at x = 0.3, 0.9, 1.2 and
    the left at 0.6, 1.2: the body travels ``(steps - 1) * stride`` = 1.2 m, and the
    swing foot moves ``stride`` in the first and last step and ``2 * stride`` in between.

Timeline
    ``t_start`` of double support (DS) in which the VRP moves from the middle of the
    feet onto the left foot; then per step a single support (SS) of
    ``(1 - ds_fraction) * period`` followed, except after the last step, by a DS of
    ``ds_fraction * period``; then ``t_end`` of DS in which the VRP returns to the
    middle of the final feet and the CoM comes to rest. ``duration`` is the sum
    (8.26 s for the default gait). Contact intervals are half-open: a swing foot is
    off the ground on ``[lift_off, touch_down)``.

DCM (Englsberger's 3-D convention)
    ``xi = x + xd / omega`` with ``omega = sqrt(g / z_com)``; the VRP is
    ``r = xi - xi_d / omega``, so ``xi_d = omega (xi - r)`` and ``xdd = omega^2 (x - r)``.
    The VRP is held ``z_com`` above the ground, so its ground projection (eCMP = ZMP
    for a constant height) is ``vrp - [0, 0, z_com]``.

    VRP waypoints are the footholds lifted by ``z_com``. The DCM is first planned for
    a VRP that jumps from foot to foot at the middle of each DS (and onto the final
    rest point ``min(1/omega, t_end/2)`` after the last touch-down); its values are
    found by backward recursion from that rest point (the middle of the last two
    footholds). Within SS the DCM is that exponential, with the VRP fixed on the
    stance foot. Each DS replaces the jump by a quintic in the DCM that matches the
    DCM and its first two derivatives at both ends, so the VRP moves continuously
    and with continuous velocity from one foot to the next. The initial DS is a
    quintic from rest; the final DS is a sextic whose extra coefficient makes the
    CoM, not only the DCM, arrive at the rest point with zero velocity.

CoM
    On every segment the DCM has the form ``P(tau) + A exp(omega tau)`` with ``P`` a
    polynomial, so ``xd = omega (xi - x)`` has the closed-form solution
    ``x = Q(tau) + A exp(omega tau) / 2 + B exp(-omega tau)`` with
    ``Q = sum_k (-1/omega)^k P^(k)``. The CoM is evaluated from it exactly (no
    numerical integration), which keeps CoM, DCM and VRP mutually consistent to
    round-off. The ground is flat, at the height of the start feet.

Feet and weight share
    A swing foot moves on a min-jerk (quintic) path in x, y and z between its two
    footholds, plus a lift ``step_height * 64 s^3 (1-s)^3`` (``s`` the swing phase)
    that peaks at mid-swing; position, velocity and acceleration are continuous and
    zero velocity / acceleration hold at lift-off and touch-down. ``support_share``,
    the weight share of the left foot, is 1 / 0 in left / right SS and follows a
    min-jerk ramp in time through each DS (0.5 at rest). It is a schedule, not the
    projection of the VRP: right after the start and near the end the VRP swings
    briefly past the middle (the CoM must be pushed before it moves), while the
    share ramps monotonically.
"""

from __future__ import annotations

import bisect
import copy
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from base.errors import BadValueError
from models.common.rbd import GRAVITY

Vec = npt.NDArray[np.float64]
FootState = tuple[Vec, Vec, Vec]

FOOT_LENGTH = 0.22
FOOT_WIDTH = 0.12


@dataclass(frozen=True)
class Gait:
    """Walking parameters (lengths in m, times in s); see the module docstring for the conventions.

    ``steps`` swing phases; ``stride`` step length (stance foot to landing point);
    ``period`` one SS plus one DS; ``ds_fraction`` the DS share of it; ``foot_y``
    lateral offset of each foothold from the walking line; ``z_com`` CoM height above
    the ground; ``step_height`` swing apex; ``t_start`` / ``t_end`` the initial and
    final DS.
    """

    steps: int = 5
    stride: float = 0.30
    period: float = 1.2
    ds_fraction: float = 0.2
    foot_y: float = 0.10
    z_com: float = 0.95
    step_height: float = 0.06
    t_start: float = 1.0
    t_end: float = 1.5
    ds_recover: float = 0.02  # after an adjusted step the next lifts off after at most this double support
    #: standing, a step is taken once the measured DCM is recover_dcm [m] from the plan's and less than
    #: recover_margin [m] inside the feet's support polygon (or outside it): the foot lifts after
    #: recover_shift [s] of weight shift and is planned to land recover_ss [s] later
    recover_dcm: float = 0.05
    recover_margin: float = 0.01
    recover_shift: float = 0.1
    recover_ss: float = 0.5
    #: in a double support between steps the next lifts off after early_lead [s] once the measured DCM
    #: is early_dcm [m] from the plan's and less than early_margin [m] inside the next stance sole's
    #: edge away from the swing foot, or beyond it (a push there: the swing foot must land beside the
    #: stance foot so that the stance foot can step out)
    early_dcm: float = 0.03
    early_margin: float = 0.03
    early_lead: float = 0.02
    #: ... or once it is less than early_toe [m] inside that sole's toe or heel, or beyond (a push
    #: forward or back, past what the ankle holds; negative: that far beyond; -math.inf never)
    early_toe: float = 0.0
    #: in the walk's own double support (at least half t_ds), a push past the next stance sole's edge
    #: away from the swing foot, sideways or forward and sideways (the DCM's deviation back along the
    #: walk at most 1 / restep_ratio of the sideways one), lifts the foot that landed last again
    #: instead, early_lead from now: it steps out towards the push (planned recover_ss long, then
    #: adjusted like any step) and the other foot closes beside it; math.inf never re-steps
    restep_ratio: float = 3.0
    #: in a single support's last contact_window [s], the measured DCM early_dcm off the plan's (pushed),
    #: the step lands at once, on its foothold, when the swing sole's measured normal force exceeds
    #: contact_fz [N] (it met the ground early)
    contact_window: float = 0.1
    contact_fz: float = 200.0

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int | np.integer) or self.steps < 1:
            raise BadValueError(f"Gait.steps must be an integer >= 1, got {self.steps!r}")
        positive = {
            "period": self.period,
            "z_com": self.z_com,
            "foot_y": self.foot_y,
            "t_start": self.t_start,
            "t_end": self.t_end,
            "ds_recover": self.ds_recover,
            "recover_dcm": self.recover_dcm,
            "recover_shift": self.recover_shift,
            "recover_ss": self.recover_ss,
            "early_dcm": self.early_dcm,
            "early_lead": self.early_lead,
            "contact_window": self.contact_window,
            "contact_fz": self.contact_fz,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise BadValueError(f"Gait.{name} must be a finite value > 0, got {value!r}")
        if not (0.0 < self.ds_fraction < 1.0):
            raise BadValueError(f"Gait.ds_fraction must lie strictly between 0 and 1, got {self.ds_fraction!r}")
        if not math.isfinite(self.stride):
            raise BadValueError(f"Gait.stride must be finite, got {self.stride!r}")
        if not (math.isfinite(self.early_margin) and 0.0 <= self.early_margin <= FOOT_WIDTH):
            raise BadValueError(f"Gait.early_margin must lie in [0, {FOOT_WIDTH}] m, got {self.early_margin!r}")
        if not (self.early_toe <= 0.5 * FOOT_LENGTH):  # -inf allowed: never for a push forward or back
            raise BadValueError(f"Gait.early_toe must be <= {0.5 * FOOT_LENGTH} m, got {self.early_toe!r}")
        if not (self.restep_ratio >= 0.0):  # inf allowed: never re-step
            raise BadValueError(f"Gait.restep_ratio must be >= 0, got {self.restep_ratio!r}")
        if not (math.isfinite(self.recover_margin) and self.recover_margin >= 0.0):
            raise BadValueError(f"Gait.recover_margin must be a finite value >= 0, got {self.recover_margin!r}")
        if not (math.isfinite(self.step_height) and self.step_height >= 0.0):
            raise BadValueError(f"Gait.step_height must be a finite value >= 0, got {self.step_height!r}")

    @property
    def t_ss(self) -> float:
        """Single-support time of one step [s]."""
        return (1.0 - self.ds_fraction) * self.period

    @property
    def t_ds(self) -> float:
        """Double-support time between two steps [s]."""
        return self.ds_fraction * self.period

    @property
    def omega(self) -> float:
        """Natural frequency of the linear inverted pendulum [1/s]."""
        return math.sqrt(GRAVITY / self.z_com)


@dataclass(frozen=True)
class Ref:
    """Planned references at one instant.

    Vectors are world-frame 3-vectors. ``vrp`` sits ``z_com`` above the ground (subtract
    ``[0, 0, z_com]`` for the eCMP / ZMP). ``feet`` maps ``"l"`` / ``"r"`` to the sole
    centre's (position, velocity, acceleration); ``contact`` is (left, right);
    ``support_share`` the left foot's weight share; ``phase`` is ``"ds"``, ``"ss-l"``
    (left stance) or ``"ss-r"``; ``step_index`` the number of touch-downs so far.
    """

    com: Vec
    com_vel: Vec
    com_acc: Vec
    dcm: Vec
    dcm_vel: Vec
    vrp: Vec
    feet: dict[str, FootState]
    contact: tuple[bool, bool]
    support_share: float
    phase: str
    step_index: int


def _poly_row(tau: float, order: int, n: int) -> Vec:
    """Row mapping polynomial coefficients (low to high) to the ``order``-th derivative at ``tau``."""
    row = np.zeros(n)
    for k in range(order, n):
        row[k] = math.perm(k, order) * tau ** (k - order)
    return row


def _diff_matrix(n: int) -> Vec:
    """Matrix taking polynomial coefficients to those of the derivative."""
    d = np.zeros((n, n))
    for k in range(1, n):
        d[k - 1, k] = k
    return d


def _com_matrix(n: int, omega: float) -> Vec:
    """Matrix taking the DCM polynomial ``P`` to the CoM particular solution ``Q``."""
    d = _diff_matrix(n)
    out = np.zeros((n, n))
    term = np.eye(n)
    for k in range(n):
        out += (-1.0 / omega) ** k * term
        term = term @ d
    return out


class _Segment:
    """One piece of the plan: DCM ``P(tau) + A e^{omega tau}`` and the matching CoM."""

    __slots__ = ("coef", "dcm_acc", "grow", "n", "omega", "phase", "share", "shrink", "t0", "t1")

    def __init__(
        self, t0: float, t1: float, p: Vec, a: Vec, x0: Vec, omega: float, phase: str, share: tuple[float, float]
    ) -> None:
        n = p.shape[0]
        d = _diff_matrix(n)
        w = omega
        q = _com_matrix(n, w) @ p
        b = x0 - q[0] - 0.5 * a
        self.t0, self.t1, self.omega, self.phase, self.share, self.n = t0, t1, w, phase, share, n
        self.coef = np.hstack([q, d @ q, d @ d @ q, p, d @ p, p - (d @ p) / w])
        self.grow = np.concatenate([0.5 * a, 0.5 * w * a, 0.5 * w * w * a, a, w * a, np.zeros(3)])
        self.shrink = np.concatenate([b, -w * b, w * w * b, np.zeros(9)])
        self.dcm_acc = (d @ d @ p, w * w * a)  # the DCM's second derivative: polynomial and exponential parts

    def dcm_state(self, t: float) -> list[Vec]:
        """The DCM and its first two derivatives at ``t``."""
        tau = t - self.t0
        powers = tau ** np.arange(self.n)
        v = self.eval(t)
        return [v[3], v[4], powers @ self.dcm_acc[0] + math.exp(self.omega * tau) * self.dcm_acc[1]]

    def eval(self, t: float) -> tuple[Vec, Vec, Vec, Vec, Vec, Vec]:
        """(com, com_vel, com_acc, dcm, dcm_vel, vrp) at time ``t``."""
        tau = t - self.t0
        powers = tau ** np.arange(self.n)
        v = powers @ self.coef + math.exp(self.omega * tau) * self.grow + math.exp(-self.omega * tau) * self.shrink
        return v[0:3], v[3:6], v[6:9], v[9:12], v[12:15], v[15:18]

    def end_com(self) -> Vec:
        return self.eval(self.t1)[0]

    def support_share(self, t: float) -> float:
        """Left-foot weight share: constant in SS, a min-jerk ramp between the end values in DS."""
        s0, s1 = self.share
        return s0 + (s1 - s0) * _min_jerk((t - self.t0) / (self.t1 - self.t0))[0]


def _at_rest(t0: float, t1: float, point: Vec, omega: float) -> _Segment:
    """A double support over ``[t0, t1)`` with the CoM, the DCM and the VRP still at ``point``."""
    return _Segment(t0, t1, point[None, :], np.zeros(3), point, omega, "ds", (0.5, 0.5))


def _other(foot: str) -> str:
    return "l" if foot == "r" else "r"


def side(foot: str) -> float:
    """Which way along y the foot's side lies: +1 for the left foot, -1 for the right."""
    return 1.0 if foot == "l" else -1.0


def _placed(at: Vec, land: npt.ArrayLike) -> Vec:
    """A foothold at ``land`` (x, y), on the ground where ``at`` stands (its z)."""
    out = at.copy()
    out[0:2] = np.asarray(land, dtype=float).reshape(2)
    return out


def _fit(rows: list[Vec], rhs: list[Vec]) -> Vec:
    """Polynomial coefficients (n x 3) from n linear conditions."""
    return np.linalg.solve(np.array(rows), np.array(rhs))


@dataclass(frozen=True)
class _Swing:
    """One swing of ``foot`` from ``start`` to ``end`` over ``[t0, t1)``; ``fade`` (time, coefficients):
    the swing was given a new end or time then, and the difference between the state it was in and
    its new path fades out by ``t1`` (a quintic, 6 x 3 coefficients from that time), so it moves on
    without a jump."""

    foot: str
    t0: float
    t1: float
    start: Vec
    end: Vec
    fade: tuple[float, Vec] | None = None


def _feet(left: npt.ArrayLike, right: npt.ArrayLike) -> dict[str, Vec]:
    return {"l": np.array(left, dtype=float).reshape(3), "r": np.array(right, dtype=float).reshape(3)}


def _swings(
    start: dict[str, Vec], footholds: list[tuple[str, Vec]], lift_off: list[float], touch_down: list[float]
) -> dict[str, list[_Swing]]:
    """Each foot's swings, each from the foot's last foothold to its next."""
    swings: dict[str, list[_Swing]] = {"l": [], "r": []}
    last = dict(start)
    for k, (foot, pos) in enumerate(footholds):
        swings[foot].append(_Swing(foot, lift_off[k], touch_down[k], last[foot], pos))
        last[foot] = pos
    return swings


def _fade(p0: Vec, v0: Vec, a0: Vec, span: float) -> Vec:
    """Coefficients (6 x 3, low to high) of the quintic from (p0, v0, a0) to rest at 0 over ``span``."""
    rows = [_poly_row(0.0, d, 6) for d in range(3)] + [_poly_row(span, d, 6) for d in range(3)]
    zero = np.zeros_like(p0)
    return _fit(rows, [p0, v0, a0, zero, zero, zero])


def _min_jerk(s: float) -> tuple[float, float, float]:
    return (
        s**3 * (10.0 - 15.0 * s + 6.0 * s * s),
        30.0 * s * s * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )


def _bump(s: float) -> tuple[float, float, float]:
    """Unit-apex lift profile ``64 s^3 (1-s)^3``, flat to second order at both ends."""
    u, du = s * (1.0 - s), 1.0 - 2.0 * s
    return 64.0 * u**3, 192.0 * u * u * du, 192.0 * (2.0 * u * du * du - 2.0 * u * u)


class Plan:
    """DCM, VRP, CoM and foot references for one straight walk; query with :meth:`at`.

    Public attributes: ``gait``, ``omega``, ``duration``, ``start`` (start sole centres),
    ``footholds`` (``(foot, position)`` per step), ``waypoints`` (VRP points: start
    middle, the stance feet, final middle), ``lift_off`` / ``touch_down`` times per
    step, ``stance`` (per step, the stance foot's sole centre), ``touch_down_dcm`` (per
    step, the planned DCM at touch-down) and ``boundaries`` (segment start times and
    ``duration``).

    :meth:`adjusted` gives the plan with the step in progress landing elsewhere or at another
    time (the step adjuster's answer), the rest of the walk moved and delayed with it, :meth:`landed`
    the plan with that step landing sooner (its foot met the ground early), :meth:`lifted` with the
    next step lifting sooner, :meth:`restepped` with the foot that landed last stepping again;
    :meth:`standing` a plan of no steps, and :meth:`recovery` that plan with a recovery step.
    """

    #: a plan that ends sooner stands at rest until then [s] (a standing plan's recovery step)
    rest_until: float = 0.0

    def __init__(
        self,
        gait: Gait,
        start_left: npt.ArrayLike = (0.0, 0.1, 0.0),
        start_right: npt.ArrayLike = (0.0, -0.1, 0.0),
    ) -> None:
        self.gait = gait
        self.omega = gait.omega
        self.start: dict[str, Vec] = _feet(start_left, start_right)
        mid = 0.5 * (self.start["l"] + self.start["r"])
        n = gait.steps
        footholds: list[tuple[str, Vec]] = []
        for k in range(1, n + 1):
            foot = "r" if k % 2 else "l"
            x = mid[0] + gait.stride * min(k, n - 1)
            footholds.append((foot, np.array([x, mid[1] + side(foot) * gait.foot_y, mid[2]])))
        lift_off = [gait.t_start + k * gait.period for k in range(n)]
        touch_down = [t + gait.t_ss for t in lift_off]
        self._build(footholds, lift_off, touch_down)
        self._set_swings(_swings(self.start, footholds, lift_off, touch_down))

    def _set_swings(self, swings: dict[str, list[_Swing]]) -> None:
        self._swings = swings
        self._swing_starts = {f: [s.t0 for s in sw] for f, sw in swings.items()}

    def _build(
        self,
        footholds: list[tuple[str, Vec]],
        lift_off: list[float],
        touch_down: list[float],
        since: tuple[float, Plan] | None = None,
    ) -> None:
        """The DCM plan of these steps: from rest at t = 0, or, with ``since = (t, old)``, ``old``'s
        segments up to ``t`` and then this plan's, its CoM continuing from ``old``'s at ``t``. In a
        single support the new plan's DCM takes over at ``t``; in a double support its quintic starts
        from ``old``'s DCM state and weight share there, so the references move on without a jump."""
        gait, w = self.gait, self.omega
        lift = np.array([0.0, 0.0, gait.z_com])
        mid = 0.5 * (self.start["l"] + self.start["r"])
        n = len(footholds)
        self.footholds = footholds
        # each step stands on the other foot, where it last landed (steps need not alternate)
        last = dict(self.start)
        stance: list[Vec] = []
        stance_foot: list[str] = []
        for foot, pos in footholds:
            other = _other(foot)
            stance.append(last[other])
            stance_foot.append(other)
            last[foot] = pos
        final_mid = 0.5 * (last["l"] + last["r"])
        #: per step: the stance foot's sole centre during its single support
        self.stance = stance
        self.waypoints: list[Vec] = [mid + lift] + [p + lift for p in stance] + [final_mid + lift]
        r = self.waypoints
        self.lift_off, self.touch_down = lift_off, touch_down
        self.duration = touch_down[-1] + gait.t_end

        ds = [lift_off[k + 1] - touch_down[k] for k in range(n - 1)]
        switch = [t + 0.5 * d for t, d in zip(touch_down[:-1], ds, strict=True)]
        switch.append(touch_down[-1] + min(1.0 / w, 0.5 * gait.t_end))
        xi_switch = [r[n + 1]] * n
        for k in range(n - 1, 0, -1):
            xi_switch[k - 1] = r[k + 1] + math.exp(-w * (switch[k] - switch[k - 1])) * (xi_switch[k] - r[k + 1])

        def xi_ss(k: int, t: float) -> Vec:
            return r[k + 1] + math.exp(w * (t - switch[k])) * (xi_switch[k] - r[k + 1])

        #: per step: the DCM at its touch-down (VRP height), what its landing point's offset is taken from
        self.touch_down_dcm: list[Vec] = [xi_ss(k, touch_down[k]) for k in range(n)]

        def ss_state(k: int, t: float) -> list[Vec]:
            e = xi_ss(k, t) - r[k + 1]
            return [e + r[k + 1], w * e, w * w * e]

        share = [1.0 if f == "l" else 0.0 for f in stance_foot]
        # pieces as (t0, t1, DCM polynomial, exponential part at t0, phase, share ends), then the CoM
        pieces: list[tuple[float, float, Vec, Vec, str, tuple[float, float]]] = []
        x0 = mid + lift
        rows = [_poly_row(0.0, d, 6) for d in range(3)] + [_poly_row(lift_off[0], d, 6) for d in range(3)]
        p = _fit(rows, [x0, np.zeros(3), np.zeros(3), *ss_state(0, lift_off[0])])
        pieces.append((0.0, lift_off[0], p, np.zeros(3), "ds", (0.5, share[0])))
        for k in range(n):
            phase = "ss-l" if stance_foot[k] == "l" else "ss-r"
            held = (share[k], share[k])
            pieces.append(
                (lift_off[k], touch_down[k], r[k + 1][None, :], xi_ss(k, lift_off[k]) - r[k + 1], phase, held)
            )
            if k < n - 1:
                rows = [_poly_row(0.0, d, 6) for d in range(3)] + [_poly_row(ds[k], d, 6) for d in range(3)]
                p = _fit(rows, [*ss_state(k, touch_down[k]), *ss_state(k + 1, lift_off[k + 1])])
                pieces.append((touch_down[k], lift_off[k + 1], p, np.zeros(3), "ds", (share[k], share[k + 1])))

        segments: list[_Segment] = []
        if since is not None:
            t_r, old = since
            segments.extend(seg for seg in old.segments() if seg.t0 < t_r)
            then = old.at(t_r)
            x0 = then.com
            kept = []
            for t0, t1, p, a, phase, sh in pieces:
                if t1 <= t_r:
                    continue
                if t0 < t_r and phase != "ds":  # the single support in progress, from t_r on
                    a, t0 = a * math.exp(w * (t_r - t0)), t_r
                elif t0 < t_r:  # the double support in progress: from the old plan's DCM at t_r to its end
                    span = t1 - t0
                    end = [_poly_row(span, d, p.shape[0]) @ p for d in range(3)]
                    rows = [_poly_row(0.0, d, 6) for d in range(3)] + [_poly_row(t1 - t_r, d, 6) for d in range(3)]
                    p, t0 = _fit(rows, [*old.dcm_state(t_r), *end]), t_r
                    sh = (then.support_share, sh[1])
                kept.append((t0, t1, p, a, phase, sh))
            pieces = kept
        for t0, t1, p, a, phase, sh in pieces:
            segments.append(_Segment(t0, t1, p, a, x0, w, phase, sh))
            x0 = segments[-1].end_com()
        t_f = gait.t_end
        decay = math.exp(-w * t_f)
        com_row = (_poly_row(t_f, 0, 7) - decay * _poly_row(0.0, 0, 7)) @ _com_matrix(7, w)
        rows = [_poly_row(0.0, d, 7) for d in range(3)] + [_poly_row(t_f, d, 7) for d in range(3)] + [com_row]
        rest = r[n + 1]
        p = _fit(rows, [*ss_state(n - 1, touch_down[-1]), rest, np.zeros(3), np.zeros(3), rest - decay * x0])
        segments.append(_Segment(touch_down[-1], self.duration, p, np.zeros(3), x0, w, "ds", (share[-1], 0.5)))
        if self.duration < self.rest_until:  # then at rest until then
            segments.append(_at_rest(self.duration, self.rest_until, rest, w))
            self.duration = self.rest_until
        self._segments: list[_Segment] = segments
        self._starts = [s.t0 for s in segments]
        self.boundaries: list[float] = [*self._starts, self.duration]

    @classmethod
    def standing(cls, gait: Gait, start_left: npt.ArrayLike, start_right: npt.ArrayLike, duration: float) -> Plan:
        """A plan of no steps: standing still for ``duration`` [s], the CoM, the DCM and the VRP over the
        middle of the feet."""
        if not (math.isfinite(duration) and duration > 0.0):
            raise BadValueError(f"a standing plan needs a duration > 0, got {duration!r}")
        plan = cls.__new__(cls)
        plan.gait, plan.omega = gait, gait.omega
        plan.start = _feet(start_left, start_right)
        rest = 0.5 * (plan.start["l"] + plan.start["r"]) + np.array([0.0, 0.0, gait.z_com])
        plan.footholds, plan.lift_off, plan.touch_down = [], [], []
        plan.stance, plan.touch_down_dcm = [], []
        plan.waypoints, plan.duration = [rest], float(duration)
        plan._segments = [_at_rest(0.0, plan.duration, rest, plan.omega)]
        plan._starts = [0.0]
        plan.boundaries = [0.0, plan.duration]
        plan._set_swings({"l": [], "r": []})
        return plan

    def recovery(self, t: float, foot: str, land: npt.ArrayLike, lift_off: float, touch_down: float) -> Plan:
        """This standing plan (:meth:`standing`, no steps) with a recovery step from ``t`` on: ``foot``
        lifts off at ``lift_off``, after a double support that moves the weight onto the other foot,
        and lands at ``land`` (x, y) at ``touch_down``; after a double support of :attr:`Gait.t_ds`
        the other foot closes beside it (``2 foot_y`` to its side, as long a single support), and the
        robot comes to rest over the middle of its feet, standing on at least as long as before."""
        if self.footholds:
            raise BadValueError("a recovery step is planned from standing still, not from a walk")
        if foot not in ("l", "r"):
            raise BadValueError(f"foot must be 'l' or 'r', not {foot!r}")
        lift_off, touch_down = float(lift_off), float(touch_down)
        if not (t < lift_off < touch_down):
            raise BadValueError(f"need t < lift_off < touch_down, got {t}, {lift_off}, {touch_down}")
        other = _other(foot)
        first = _placed(self.start[foot], land)
        close = touch_down + self.gait.t_ds
        footholds = [(foot, first), (other, self._beside(first, other))]
        lifts, touches = [lift_off, close], [touch_down, close + (touch_down - lift_off)]
        return self._replanned(t, footholds, lifts, touches, rest_until=self.duration)

    def _beside(self, at: Vec, foot: str) -> Vec:
        """Where ``foot`` closes beside a foot standing at ``at``: ``2 foot_y`` to ``foot``'s side."""
        return at + np.array([0.0, 2.0 * self.gait.foot_y * side(foot), 0.0])

    def _replanned(
        self, t: float, footholds: list[tuple[str, Vec]], lifts: list[float], touches: list[float], **attrs: float
    ) -> Plan:
        """A copy of this plan (``attrs`` set on it) with these steps from ``t`` on: DCM and CoM
        replanned from this plan's state at ``t``, each foot's swings from its footholds."""
        plan = copy.copy(self)
        for name, value in attrs.items():
            setattr(plan, name, value)
        plan._build(footholds, lifts, touches, since=(t, self))
        plan._set_swings(_swings(self.start, footholds, lifts, touches))
        return plan

    def segments(self) -> list[_Segment]:
        """The plan's pieces in time order (a replanned plan's begin with those it was made from)."""
        return self._segments

    def step_at(self, t: float) -> int | None:
        """The step whose single support holds ``t``, if any."""
        k = bisect.bisect_right(self.lift_off, t) - 1
        return k if k >= 0 and t < self.touch_down[k] else None

    def dcm_state(self, t: float) -> list[Vec]:
        """The planned DCM and its first two derivatives at ``t`` (inside the plan)."""
        return self._segments[bisect.bisect_right(self._starts, t) - 1].dcm_state(t)

    def adjusted(self, t: float, land: npt.ArrayLike, touch_down: float) -> Plan:
        """This plan with the step in progress at ``t`` landing at ``land`` (x, y) at ``touch_down``: the
        later footholds move with it and the later times are delayed by as much (less what the next
        double support is cut to ``gait.ds_recover``, when the step changed), the DCM and CoM are
        planned anew from ``t`` (the CoM from this plan's there) and the swing foot goes from its
        planned state at ``t`` to the new foothold."""
        k = self._stepping(t)
        touch_down = float(touch_down)
        if not touch_down > t:
            raise BadValueError(f"the step must land after t = {t} s, not at {touch_down} s")
        shift = np.zeros(3)
        shift[0:2] = np.asarray(land, dtype=float).reshape(2) - self.footholds[k][1][0:2]
        delay = touch_down - self.touch_down[k]
        if k + 1 < len(self.lift_off) and (delay or shift.any()):  # then lifts off after at most ds_recover
            delay += min(0.0, self.gait.ds_recover - (self.lift_off[k + 1] - self.touch_down[k]))
        footholds = self.footholds[:k] + [(f, p + shift) for f, p in self.footholds[k:]]
        lift_off = self.lift_off[: k + 1] + [x + delay for x in self.lift_off[k + 1 :]]
        touch = self.touch_down[:k] + [touch_down] + [x + delay for x in self.touch_down[k + 1 :]]
        return self._step_replanned(t, k, footholds, lift_off, touch)

    def landed(self, t: float, touch_down: float) -> Plan:
        """This plan with the step in progress at ``t`` landing on its foothold at ``touch_down``,
        sooner than planned (its foot met the ground early); the later footholds and times stay (the
        next double support is as much longer)."""
        k = self._stepping(t)
        touch_down = float(touch_down)
        if not t < touch_down <= self.touch_down[k]:
            raise BadValueError(f"need t < touch_down <= {self.touch_down[k]} s, got {t}, {touch_down}")
        touch = [*self.touch_down[:k], touch_down, *self.touch_down[k + 1 :]]
        return self._step_replanned(t, k, self.footholds, self.lift_off, touch)

    def _stepping(self, t: float) -> int:
        """The step in single support at ``t``; refused when there is none."""
        k = self.step_at(t)
        if k is None:
            raise BadValueError(f"no step is in single support at t = {t} s")
        return k

    def _step_replanned(
        self, t: float, k: int, footholds: list[tuple[str, Vec]], lift_off: list[float], touch: list[float]
    ) -> Plan:
        """The plan replanned from ``t`` with these steps, step ``k`` (in single support at ``t``)
        changed: its swing foot goes from its planned state at ``t`` into its new path."""
        foot = self.footholds[k][0]
        plan = self._replanned(t, footholds, lift_off, touch)
        was = self._foot(foot, t)[0]
        swings = plan._swings
        current = bisect.bisect_right(self._swing_starts[foot], t) - 1
        new = swings[foot][current]
        p, v, a = (x - y for x, y in zip(was, self._swing_path(new, t), strict=True))
        swings[foot][current] = replace(new, fade=(t, _fade(p, v, a, new.t1 - t)))
        plan._set_swings(swings)
        return plan

    def next_step(self, t: float) -> int | None:
        """The step that lifts off next, when ``t`` is in the double support before it."""
        k = bisect.bisect_right(self.touch_down, t) - 1
        return k + 1 if 0 <= k < len(self.lift_off) - 1 and t < self.lift_off[k + 1] else None

    def lifted(self, t: float, lift_off: float) -> Plan:
        """This plan with the step that lifts off next after the double support at ``t`` lifting off at
        ``lift_off`` instead (sooner), the rest of the walk moved as much earlier; the DCM and CoM are
        planned anew from ``t``, the double support's rest from the old plan's DCM state there."""
        j = self.next_step(t)
        if j is None:
            raise BadValueError(f"no step waits in double support at t = {t} s")
        lift_off = float(lift_off)
        if not (t < lift_off <= self.lift_off[j]):
            raise BadValueError(f"need t < lift_off <= {self.lift_off[j]} s, got {t}, {lift_off}")
        shift = lift_off - self.lift_off[j]
        lifts = self.lift_off[:j] + [x + shift for x in self.lift_off[j:]]
        touches = self.touch_down[:j] + [x + shift for x in self.touch_down[j:]]
        return self._replanned(t, self.footholds, lifts, touches)

    def restepped(self, t: float, land: npt.ArrayLike, lift_off: float, touch_down: float) -> Plan:
        """This plan with one more step in the double support at ``t``: the foot that landed last lifts
        again at ``lift_off`` and lands at ``land`` (x, y) at ``touch_down``; the step that was to lift
        next closes beside it (``2 foot_y`` to its side) after a double support of ``gait.ds_recover``,
        and the rest of the walk moves as far as the new step did, and as much later."""
        j = self.next_step(t)
        if j is None:
            raise BadValueError(f"no step waits in double support at t = {t} s")
        lift_off, touch_down = float(lift_off), float(touch_down)
        if not (t < lift_off < touch_down):
            raise BadValueError(f"need t < lift_off < touch_down, got {t}, {lift_off}, {touch_down}")
        foot, was = self.footholds[j - 1]
        closing = self.footholds[j][0]
        if closing == foot:
            raise BadValueError(f"the step due at t = {t} s is the foot that landed last's again: nothing to close")
        out = _placed(was, land)
        shift = out - was
        delay = touch_down + self.gait.ds_recover - self.lift_off[j]
        footholds = [*self.footholds[:j], (foot, out), (closing, self._beside(out, closing))]
        footholds += [(f, p + shift) for f, p in self.footholds[j + 1 :]]
        lifts = [*self.lift_off[:j], lift_off, *(x + delay for x in self.lift_off[j:])]
        touches = [*self.touch_down[:j], touch_down, *(x + delay for x in self.touch_down[j:])]
        return self._replanned(t, footholds, lifts, touches)

    def _swing_path(self, sw: _Swing, t: float) -> FootState:
        """The swing's own path at ``t``: min-jerk from its start to its end plus the lift."""
        span = sw.t1 - sw.t0
        s = (t - sw.t0) / span
        h, dh, ddh = _min_jerk(s)
        b, db, ddb = _bump(s)
        delta = sw.end - sw.start
        up = np.array([0.0, 0.0, self.gait.step_height])
        return sw.start + h * delta + b * up, (dh * delta + db * up) / span, (ddh * delta + ddb * up) / span**2

    def _foot(self, foot: str, t: float) -> tuple[FootState, bool]:
        """Foot state at ``t`` and whether the foot is in contact."""
        zero = np.zeros(3)
        i = bisect.bisect_right(self._swing_starts[foot], t) - 1
        if i < 0:
            return (self.start[foot].copy(), zero, zero.copy()), True
        sw = self._swings[foot][i]
        if t >= sw.t1:
            return (sw.end.copy(), zero, zero.copy()), True
        pos, vel, acc = self._swing_path(sw, t)
        if sw.fade is not None:  # plus what is left of the difference from the state it was in
            t_r, coef = sw.fade
            for d, out in enumerate((pos, vel, acc)):
                out += _poly_row(t - t_r, d, 6) @ coef
        return (pos, vel, acc), False

    def at(self, t: float) -> Ref:
        """References at time ``t`` [s]; before 0 and after :attr:`duration` the rest state."""
        t = float(t)
        zero = np.zeros(3)
        if t <= 0.0 or t >= self.duration:
            point = self.waypoints[0] if t <= 0.0 else self.waypoints[-1]
            com, com_vel, com_acc = point.copy(), zero, zero.copy()
            dcm, dcm_vel, vrp = point.copy(), zero.copy(), point.copy()
            phase, share = "ds", 0.5
        else:
            seg = self._segments[bisect.bisect_right(self._starts, t) - 1]
            com, com_vel, com_acc, dcm, dcm_vel, vrp = seg.eval(t)
            phase, share = seg.phase, seg.support_share(t)
        left, left_contact = self._foot("l", t)
        right, right_contact = self._foot("r", t)
        return Ref(
            com=com,
            com_vel=com_vel,
            com_acc=com_acc,
            dcm=dcm,
            dcm_vel=dcm_vel,
            vrp=vrp,
            feet={"l": left, "r": right},
            contact=(left_contact, right_contact),
            support_share=share,
            phase=phase,
            step_index=bisect.bisect_right(self.touch_down, t),
        )

    def sample(self, dt: float = 1e-3) -> tuple[Vec, list[Ref]]:
        """Times ``0, dt, ..`` up to :attr:`duration` and the references there."""
        times = np.arange(0.0, self.duration + 0.5 * dt, dt)
        return times, [self.at(t) for t in times]


def plot(plan: Plan, path: str | Path, dt: float = 0.01) -> Path:
    """PNG of the planned CoM, DCM and ground VRP (x(t), y(t), top view with footholds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    times, refs = plan.sample(dt)
    ground = np.array([0.0, 0.0, plan.gait.z_com])
    series = {
        "CoM": np.array([r.com for r in refs]),
        "DCM": np.array([r.dcm for r in refs]),
        "VRP (ground)": np.array([r.vrp - ground for r in refs]),
    }
    styles = {"CoM": "k-", "DCM": "b--", "VRP (ground)": "r-"}
    fig = plt.figure(figsize=(10, 10))
    grid = fig.add_gridspec(3, 1, height_ratios=(1.0, 1.0, 1.1))
    ax_x, ax_y, ax_top = (fig.add_subplot(grid[i]) for i in range(3))
    for name, data in series.items():
        ax_x.plot(times, data[:, 0], styles[name], lw=1.2, label=name)
        ax_y.plot(times, data[:, 1], styles[name], lw=1.2, label=name)
        ax_top.plot(data[:, 0], data[:, 1], styles[name], lw=1.2, label=name)
    for ax, label in ((ax_x, "x [m]"), (ax_y, "y [m]")):
        for t in plan.touch_down:
            ax.axvline(t, color="0.8", lw=0.6)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax_x.legend(loc="upper left", fontsize=8)
    ax_y.set_xlabel("t [s]")
    feet = [("l", plan.start["l"]), ("r", plan.start["r"]), *plan.footholds]
    for i, (foot, pos) in enumerate(feet):
        colour = "tab:green" if foot == "l" else "tab:orange"
        corner = (pos[0] - 0.5 * FOOT_LENGTH, pos[1] - 0.5 * FOOT_WIDTH)
        ax_top.add_patch(Rectangle(corner, FOOT_LENGTH, FOOT_WIDTH, fill=False, ec=colour, lw=1.0))
        ax_top.annotate(
            "0" if i < 2 else str(i - 1), (pos[0], pos[1]), ha="center", va="center", fontsize=7, color=colour
        )
    ax_top.set_aspect("equal")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.grid(alpha=0.3)
    ax_top.legend(loc="upper center", ncol=3, fontsize=8)
    g = plan.gait
    fig.suptitle(f"DCM plan: {g.steps} steps, stride {g.stride} m, period {g.period} s, z_com {g.z_com} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
