"""Plain numpy six-track kinematics and control law: a CasADi-free reference and benchmark baseline.

Written from the parameters alone (not from the symbolic model): the geometry is
evaluated for all six legs at once, the smallest singular value comes from
``np.linalg.svd`` and the damped least-squares solve from ``np.linalg.solve``.
Function and argument names match the CasADi functions of ``models.sixtrack``;
one output is returned as an array (a float for a scalar), several as a tuple.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from models.common.linalg import rot_rpy_np as rot_rpy
from models.sixtrack.params import N_LEGS, SixTrackParams, load_params

ArrayLike = Any
#: Columns of the system Jacobian driven by the controller (vr, vl, flipper rates) and the passive ones.
ACTIVE = np.array([0, 1, *(3 + 2 * i for i in range(N_LEGS))])
PASSIVE = np.array([2 + 2 * i for i in range(N_LEGS)])
_LEGS = np.arange(N_LEGS)


def _sign(x: float) -> float:
    return float((x > 0) - (x < 0))


class SixTrackRef:
    """The six-track functions for one parameter set (constants precomputed once)."""

    def __init__(self, p: SixTrackParams | None = None) -> None:
        self.p = p if p is not None else load_params()
        self._base = np.array(self.p.mounts)
        # mount + the constant lateral offset to the track plane: the end points' y never changes
        self._base[:, 1] += [self.p.lateral_sign(i + 1) * self.p.D for i in range(N_LEGS)]

    def _legs(self, theta: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """End points (6x3) and leg Jacobians (6x3x2) in the body frame."""
        p = self.p
        th = np.asarray(theta, dtype=float).reshape(N_LEGS, 2)
        ang = np.empty((2, N_LEGS))  # cantilever angle, wing-wheel direction
        ang[0] = th[:, 0]
        ang[1] = th[:, 0] + th[:, 1] + p.delta
        c, s = np.cos(ang), np.sin(ang)
        hc12, hs12 = (p.T / 2) * c[1], (p.T / 2) * s[1]
        a = p.L * c[0] + hc12  # in-plane coordinates of the wing-wheel centre
        b = p.L * s[0] + hs12
        pts = self._base.copy()
        pts[:, 0] += a
        pts[:, 2] -= b
        jl = np.zeros((N_LEGS, 3, 2))
        jl[:, 0, 0], jl[:, 0, 1] = -b, -hs12
        jl[:, 2, 0], jl[:, 2, 1] = -a, -hc12
        return pts, jl

    def _jac(self, pts: np.ndarray, jl: np.ndarray, rot: np.ndarray, rho: ArrayLike) -> np.ndarray:
        """System Jacobian (18x14) from end points, leg Jacobians, attitude and slip.

        Built per leg in the body frame (track columns, then the leg's own 3x2
        block on the diagonal) and rotated to the world frame in one product.
        """
        jb = np.zeros((N_LEGS, 3, 2 + 2 * N_LEGS))
        turn_x, turn_y = -pts[:, 1] / self.p.B, pts[:, 0] / self.p.B
        kr, kl = 1 - rho[0], 1 - rho[1]
        jb[:, 0, 0], jb[:, 1, 0] = (0.5 + turn_x) * kr, turn_y * kr
        jb[:, 0, 1], jb[:, 1, 1] = (0.5 - turn_x) * kl, -turn_y * kl
        jb[_LEGS, :, 2 + 2 * _LEGS] = jl[:, :, 0]
        jb[_LEGS, :, 3 + 2 * _LEGS] = jl[:, :, 1]
        return (rot @ jb).reshape(3 * N_LEGS, 2 + 2 * N_LEGS)

    def _damping(self, sig: float, eps: float, lambda_max: float) -> float:
        return 0.0 if sig >= eps else (1 - (sig / eps) ** 2) * lambda_max**2

    def end_points_body(self, theta: ArrayLike) -> np.ndarray:
        """Stacked wing-wheel centres (18) in the body frame."""
        return self._legs(theta)[0].ravel()

    def leg_jacobians(self, theta: ArrayLike) -> np.ndarray:
        """The six 3x2 leg Jacobians stacked into 18x2."""
        return self._legs(theta)[1].reshape(3 * N_LEGS, 2)

    def slip_ratios(self, v: ArrayLike) -> np.ndarray:
        """``[rho_r, rho_l]`` of the skid-steer slip law."""
        p = self.p
        vr, vl = np.asarray(v, dtype=float).ravel().tolist()
        mag = min(p.rho_max, (abs(vr - vl) / max(abs(vr + vl), p.v_eps)) ** p.slip_n)
        side = _sign(vr * vl) * _sign(abs(vr) - abs(vl))
        return np.array([side * mag, -side * mag])

    def jac_system(self, theta: ArrayLike, rpy: ArrayLike, rho: ArrayLike) -> np.ndarray:
        """World-frame end-point velocities per unit ``u`` (18x14)."""
        pts, jl = self._legs(theta)
        return self._jac(pts, jl, rot_rpy(rpy), np.ravel(rho))

    def jac_split(self, theta: ArrayLike, rpy: ArrayLike, rho: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Active (18x8) and passive (18x6) columns of the system Jacobian."""
        jac = self.jac_system(theta, rpy, rho)
        return jac[:, ACTIVE], jac[:, PASSIVE]

    def sigma_min_est(self, Jt: ArrayLike) -> float:
        """Smallest singular value (exact, by SVD)."""
        return float(np.linalg.svd(Jt, compute_uv=False)[-1])

    def dls_pinv(self, Jt: ArrayLike, eps: float, lambda_max: float) -> np.ndarray:
        """Damped pseudo-inverse ``(Jt' Jt + eta2 I)^-1 Jt'`` (8x18) with adaptive damping."""
        jt = np.asarray(Jt, dtype=float)
        eta2 = self._damping(self.sigma_min_est(jt), float(eps), float(lambda_max))
        return np.linalg.solve(jt.T @ jt + eta2 * np.eye(jt.shape[1]), jt.T)

    def measured_slip(self, rpy: ArrayLike, vel: ArrayLike, omega_z: float, belt: ArrayLike, rho_f: ArrayLike):
        """Filtered slip ratios from the motion (the law's prediction for belts below ``v_eps``)."""
        p = self.p
        fwd = float((rot_rpy(rpy).T @ np.ravel(vel))[0])
        belt = np.ravel(belt)
        ground = np.array([fwd + omega_z * p.B / 2, fwd - omega_z * p.B / 2])
        law = self.slip_ratios(belt)
        raw = np.array([1 - ground[k] / belt[k] if abs(belt[k]) > p.v_eps else law[k] for k in range(2)])
        raw = np.clip(raw, -p.rho_max, p.rho_max)
        return np.ravel(rho_f) + p.slip_alpha * (raw - np.ravel(rho_f))

    def ctrl(
        self,
        pos: ArrayLike,
        rpy: ArrayLike,
        vel: ArrayLike,
        omega_z: float,
        theta: ArrayLike,
        dtheta_p: ArrayLike,
        belt: ArrayLike,
        pd: ArrayLike,
        pd_s: ArrayLike,
        com_d: ArrayLike,
        sd_max: float,
        sd_cap: float,
        dt: float,
        slip_gain: float,
        rho_f: ArrayLike,
        dtheta_f: ArrayLike,
        s: float,
        sd: float,
    ) -> tuple:
        """One control step: ``(u, rho, sigma_min, eta2, err_norm, rho_f_next, dtheta_f_next, s_next,
        sd_next)``."""
        p = self.p
        rho_next = self.measured_slip(rpy, vel, float(omega_z), belt, rho_f)
        rho = float(slip_gain) * rho_next
        rot = rot_rpy(rpy)
        pts, jl = self._legs(theta)
        jac = self._jac(pts, jl, rot, rho)
        jt, d = jac[:, ACTIVE], jac[:, PASSIVE]
        err = (np.reshape(pd, (N_LEGS, 3)) - (pts @ rot.T + np.ravel(pos))).ravel()
        sig = self.sigma_min_est(jt)
        eta2 = self._damping(sig, p.eps, p.lambda_max)
        dtheta_next = np.ravel(dtheta_f) + p.passive_alpha * (np.ravel(dtheta_p) - np.ravel(dtheta_f))
        err_norm = np.linalg.norm(err.reshape(N_LEGS, 3), axis=1)
        # the pace: the plan's fastest (capped), slowed by the errors, rising at most pace_accel
        # the shape error: each end point's error less the mean and less the best-fit turn about z
        rel = pts @ rot.T
        legs = err.reshape(N_LEGS, 3)
        dev = legs - legs.mean(axis=0)
        arm = np.column_stack([-rel[:, 1], rel[:, 0], np.zeros(N_LEGS)])
        arm -= arm.mean(axis=0)
        turn = float(np.sum(arm * dev) / np.sum(arm * arm))
        shape = float(np.max(np.linalg.norm(dev - turn * arm, axis=1)))
        excess = max(shape - p.pace_err_free, 0.0) / p.pace_err_half
        heading = rot[:2, 0] / max(1e-6, float(np.hypot(rot[0, 0], rot[1, 0])))
        trail = max(float((np.ravel(com_d)[:2] - np.ravel(pos)[:2]) @ heading), 0.0)
        slow = 1.0 + excess**p.pace_shape + (trail / p.pace_com_half) ** p.pace_shape
        top = min(float(sd_max), float(sd_cap)) * max(1.0 / slow, p.pace_min_share)
        sd_next = max(0.0, min(top, float(sd) + p.pace_accel * float(dt)))
        pd_dot = np.ravel(pd_s) * sd_next
        # lateral steering: yaw rate K_lat * v * e_lat about the CoM, saturating at K * approach_max
        x_h = np.array([rot[0, 0], rot[1, 0], 0.0]) / max(1e-6, float(np.hypot(rot[0, 0], rot[1, 0])))
        y_h = np.array([-x_h[1], x_h[0], 0.0])
        e_lat = float(np.mean(err.reshape(N_LEGS, 3) @ y_h))
        bound = p.K * p.approach_max
        w = bound * np.tanh(p.K_lat * float(np.ravel(vel) @ x_h) * e_lat / bound)
        steer = (w * np.column_stack([-rel[:, 1], rel[:, 0], np.zeros(N_LEGS)])).ravel()
        # the error feedback takes the offset (the mean error) clipped to offset_max
        offset = legs.mean(axis=0)
        clipped = (dev + offset * min(1.0, p.offset_max / max(float(np.linalg.norm(offset)), 1e-300))).ravel()
        gram = jt.T @ jt + eta2 * np.eye(jt.shape[1])
        u = np.linalg.solve(gram, jt.T @ (pd_dot - d @ dtheta_next))
        # the feedback's own solution, its belts' turn (half their difference) saturated smoothly
        u_fb = np.linalg.solve(gram, jt.T @ (steer + p.K * clipped))
        half, limit = 0.5 * (u_fb[0] - u_fb[1]), p.turn_fb_max * p.B / 2
        u_fb[:2] += (limit * np.tanh(half / limit) - half) * np.array([1.0, -1.0])
        u += u_fb
        th = np.ravel(theta)
        q = th[0::2] + th[1::2] + p.delta
        u[2:] = np.clip(u[2:], p.incl_gain * (p.incl_min - q), p.incl_gain * (p.incl_max - q))
        u /= max(1.0, np.max(np.abs(u[:2])) / p.v_track_max)
        u[2:] = np.clip(u[2:], -p.flipper_rate_max, p.flipper_rate_max)
        fwd = float((rot.T @ np.ravel(vel))[0])
        ground = np.array([fwd + omega_z * p.B / 2, fwd - omega_z * p.B / 2])
        # the traction limit on the belts, led past it by the drive's lag
        allowed = np.abs(ground) + p.belt_slip_max
        now = np.abs(np.ravel(belt))
        lead = now + (allowed - now) / (1.0 - np.exp(-float(dt) / p.belt_lag))
        over = float(np.max(np.abs(u[:2]) / np.maximum(allowed, lead)))
        u[:2] /= max(1.0, 1.0 + float(slip_gain) * (over - 1.0))
        return u, rho, sig, eta2, err_norm, rho_next, dtheta_next, float(s) + sd_next * float(dt), sd_next

    def functions(self) -> dict[str, Callable[..., Any]]:
        """Every reference function by its CasADi name (keyword arguments = CasADi input names)."""
        names = [
            "end_points_body",
            "leg_jacobians",
            "slip_ratios",
            "jac_system",
            "jac_split",
            "sigma_min_est",
            "dls_pinv",
            "ctrl",
        ]
        return {n: getattr(self, n) for n in names}


#: The reference for ``params.toml``; the module-level functions below are its methods.
REF = SixTrackRef()
end_points_body = REF.end_points_body
leg_jacobians = REF.leg_jacobians
slip_ratios = REF.slip_ratios
jac_system = REF.jac_system
jac_split = REF.jac_split
sigma_min_est = REF.sigma_min_est
dls_pinv = REF.dls_pinv
ctrl = REF.ctrl
