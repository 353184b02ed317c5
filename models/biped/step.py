"""The biped's step adjuster: where the swing foot lands and when, from the measured DCM.

In single support the VRP stays on the stance foot ``r``, so the DCM runs away from it as
``xi(t + T) = r + (xi - r) e^{omega T}``. Landing at ``u`` after ``T`` more seconds leaves the
DCM offset ``b = xi(t + T) - u``; the plan's own touch-down has the nominal offset ``b_nom``.
With ``tau = e^{omega T}`` (Khadiv et al.'s step-timing variable) the offset is linear in the
unknowns, ``b = r + (xi - r) tau - u``, and the adjuster solves

    minimise  w_step |u - u_nom|^2 + w_offset |b - b_nom|^2 + w_time (tau - tau_nom)^2
    subject to  the landing point in a box about the stance foot, in the walking frame (heading
                ``psi``): forward within +-length_max, sideways between width_min (no crossing)
                and width_max on the swing foot's side; and tau within the times allowed:
                T >= t_min - elapsed (a minimum single support), T >= t_react (the swing foot
                is not asked to land at once) and T <= t_max - elapsed; in the plan's last
                t_react the foot is landing and the plan's step is kept.

Units: lengths in m, times in s; ``tau`` is dimensionless. For a given ``tau`` the two axes of
``u`` separate and each is a clipped scalar quadratic; what remains, the cost as a function of
``tau``, is convex (a partial minimum of a convex function over a box) with a monotone, piecewise
linear derivative, whose zero in the allowed interval is bracketed by bisection and then taken
on the line through the bracket's ends: to round-off where no clip starts or stops inside the last
bracket, within it otherwise. The swing foot's reach, ``|u - swing| <= v_swing T``, couples the
two: the problem is solved again with the lower bound on ``T`` raised to the time the last
solution needs (a later landing has the DCM further out, so the need only grows, to a bound the box
sets), ``REACH_PASSES`` times, and what is still out of reach is drawn back towards the swing foot
along the line between.

The ankles come first: a CoP held ``c`` off the sole centre for the remaining time ``T`` moves the
touch-down DCM by ``c (e^{omega T} - 1)``, so a deviation of the measured DCM from the plan's up to
``c (1 - e^{-omega T})`` (``c`` = ``ankle_x`` / ``ankle_y``, per axis of the walking frame) is left
to them and the step answers only what lies beyond. When nothing pushes the robot, the measured DCM
is within that of the plan's, whose touch-down has offset ``b_nom`` at ``(u_nom, tau_nom)``: the
solution is the plan's step, unchanged; ``offset`` is the touch-down offset of that excess. A NaN
input gives NaN outputs (the bounds inside would turn it into a finite step), for the caller to see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from models.common.linalg import Sym

#: Bisection steps on tau: the allowed interval (at most e^{omega t_max} wide) halves each step, to
#: 1/65536 of its width, and the slope's zero on the line through the last bracket's ends ends it.
BISECTIONS = 16
#: Solves with the lower bound on the time raised to what the last solution needs to be reached.
REACH_PASSES = 3


@dataclass(frozen=True)
class StepParams:
    """``[step]`` of ``params.toml``: the box, the times, the reach and the weights."""

    length_max: float  # forward and backward reach from the stance foot [m]
    width_min: float  # least sideways distance from the stance foot, on the swing foot's side [m]
    width_max: float  # most sideways distance [m]
    t_min: float  # least single-support time [s]
    t_max: float  # most single-support time [s]
    v_swing: float  # the swing foot's fastest horizontal speed [m/s]
    w_step: float  # weight on the landing point's change [1/m^2]
    w_offset: float  # weight on the DCM offset's error at touch-down [1/m^2]
    w_time: float  # weight on tau's change
    t_react: float  # the least time left to land after a change, unless the plan's own is less [s]
    ankle_x: float  # the CoP's reach left to the ankles, forward and back of the sole centre [m]
    ankle_y: float  # ... and sideways [m]


def _clip(x: Sym, lo: Sym, hi: Sym) -> ca.SX:
    return ca.fmin(hi, ca.fmax(lo, x))


def _rotate(psi: Sym, v: Sym) -> ca.SX:
    """``v`` (2) turned by ``psi`` (from the walking frame to the world frame)."""
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


class StepAdjuster:
    """The adjuster for the pendulum frequency ``omega`` and the limits ``p``."""

    def __init__(self, omega: float, p: StepParams) -> None:
        self.omega, self.p = omega, p

    def _solve(self, d: Sym, n: Sym, bn: Sym, lo: list[Sym], hi: list[Sym], tau_lo: Sym, tau_hi: Sym, tau_n: Sym):
        """The minimiser ``(v, tau)`` in the walking frame, all relative to the stance foot: ``d`` the
        DCM's offset from it now, ``n`` the nominal landing point, ``bn`` the nominal offset."""
        p = self.p
        wu, wb, wt = p.w_step, p.w_offset, p.w_time

        def step_at(tau: Sym) -> list[ca.SX]:
            return [_clip((wu * n[a] + wb * (d[a] * tau - bn[a])) / (wu + wb), lo[a], hi[a]) for a in range(2)]

        def slope(tau: Sym) -> Sym:  # half the cost's derivative in tau (envelope theorem)
            v = step_at(tau)
            return sum(wb * d[a] * (d[a] * tau - bn[a] - v[a]) for a in range(2)) + wt * (tau - tau_n)

        a, b = tau_lo, tau_hi
        sa, sb = slope(a), slope(b)
        for _ in range(BISECTIONS):
            mid = 0.5 * (a + b)
            sm = slope(mid)
            up = sm > 0
            a, b = ca.if_else(up, a, mid), ca.if_else(up, mid, b)
            sa, sb = ca.if_else(up, sa, sm), ca.if_else(up, sm, sb)
        # the slope's zero on the line through the bracket's ends: exact when no clip of the landing
        # point starts or stops inside it; the bracket's end when the minimum is at an end of the interval
        tau = _clip(a - sa * (b - a) / ca.fmax(sb - sa, 1e-30), a, b)
        return ca.vertcat(*step_at(tau)), tau

    def function(self) -> ca.Function:
        """``step_adjust``: from the measured DCM, the landing point and the single support's remaining
        time (see the module docstring); inputs and outputs are ground-plane (x, y) in the world frame."""
        p, w = self.p, self.omega
        dcm = ca.SX.sym("dcm", 2)
        stance = ca.SX.sym("stance", 2)
        swing = ca.SX.sym("swing", 2)
        u_nom = ca.SX.sym("u_nom", 2)
        b_nom = ca.SX.sym("b_nom", 2)
        t_nom = ca.SX.sym("t_nom")
        elapsed = ca.SX.sym("elapsed")
        side = ca.SX.sym("side")
        psi = ca.SX.sym("psi")

        # what the ankles can still mend is left to them: the DCM's deviation from the plan's beyond
        # the CoP's reach times (1 - e^{-omega T}), the most a CoP held off the sole centre moves it
        plan = stance + (u_nom + b_nom - stance) * ca.exp(-w * t_nom)
        dev = _rotate(-psi, dcm - plan)
        room = 1 - ca.exp(-w * ca.fmax(t_nom, 0.0))
        margin = (p.ankle_x * room, p.ankle_y * room)
        excess = ca.vertcat(*(dev[a] - _clip(dev[a], -margin[a], margin[a]) for a in range(2)))
        d = _rotate(-psi, plan - stance) + excess
        n = _rotate(-psi, u_nom - stance)
        bn = _rotate(-psi, b_nom)
        reach = _rotate(-psi, swing - stance)
        left = side > 0
        lo: list[Sym] = [ca.SX(-p.length_max), ca.if_else(left, p.width_min, -p.width_max)]
        hi: list[Sym] = [ca.SX(p.length_max), ca.if_else(left, p.width_max, -p.width_min)]
        t_lo = ca.fmax(p.t_min - elapsed, p.t_react)
        t_hi = ca.fmax(p.t_max - elapsed, t_lo)
        tau_lo, tau_hi = ca.exp(w * t_lo), ca.exp(w * t_hi)
        tau_n = _clip(ca.exp(w * t_nom), tau_lo, tau_hi)
        low = tau_lo
        for _ in range(REACH_PASSES):
            v, tau = self._solve(d, n, bn, lo, hi, low, tau_hi, _clip(tau_n, low, tau_hi))
            need = ca.norm_2(v - reach) / p.v_swing  # the time the swing foot needs to get there
            low = _clip(ca.exp(w * need), low, tau_hi)
        t_left = ca.log(tau) / w
        gap = v - reach
        v = reach + gap * ca.fmin(1.0, p.v_swing * t_left / ca.fmax(ca.norm_2(gap), 1e-9))
        v = ca.vertcat(*(_clip(v[a], lo[a], hi[a]) for a in range(2)))
        # in its last t_react the swing foot is landing: the step is left as planned
        late = t_nom < p.t_react
        u = ca.if_else(late, u_nom, stance + _rotate(psi, v))
        tau = ca.if_else(late, ca.exp(w * t_nom), tau)
        t_left = ca.if_else(late, t_nom, t_left)
        offset = stance + (plan + _rotate(psi, excess) - stance) * tau - u
        inputs = [dcm, stance, swing, u_nom, b_nom, t_nom, elapsed, side, psi]
        finite = ca.SX(1)
        for e in ca.vertsplit(ca.vertcat(*inputs)):
            finite = ca.logic_and(finite, ca.fabs(e) < ca.inf)
        return ca.Function(
            "step_adjust",
            inputs,
            [ca.if_else(finite, out, math.nan) for out in (u, t_left, offset, tau)],
            ["dcm", "stance", "swing", "u_nom", "b_nom", "t_nom", "elapsed", "side", "psi"],
            ["u", "t_left", "offset", "tau"],
        )
