"""The biped's control tick from the generated library: ``biped_wbc_step`` (QP data, solve, torques)."""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass

import numpy as np

from models.biped.tick import STATE_LAYOUT, check
from runtime.host import host_library
from runtime.loader import Library


@dataclass(frozen=True)
class Tick:
    status: int  # 0 ok, BIPED_WBC_FALLBACK after a failed solve
    tau: np.ndarray
    x: np.ndarray
    qp_status: int
    qp_iterations: int
    com: np.ndarray  # CoM, its velocity and the DCM (x, y) as the controller computed them
    com_vel: np.ndarray
    dcm: np.ndarray
    wall_us: float  # the C call alone (assembly, solve, torques), wall clock


class WBCController:
    """Calls the generated C tick; keeps the applied torques for the torque-rate cost.

    The out structs and the constants come from the library's manifest, which holds the tick's
    declaration (:mod:`models.biped.tick`) as the generated ``biped_wbc_ports.h`` was rendered from it."""

    def __init__(self, precision: str = "double", lib: Library | None = None) -> None:
        self.lib = lib or host_library("biped", precision)
        check(self.lib.manifest)
        #: The tick's own status after a failed solve.
        self.FALLBACK = int(self.lib.const("BIPED_WBC_FALLBACK"))
        self.nj = int(self.lib.const("BIPED_WBC_NJ"))
        fn = self.lib.functions["wbc_qp"]
        self._fn = fn
        self.Out = self.lib.struct("biped_wbc_out")
        self._step = self.lib.symbol("biped_wbc_step")
        self._step.argtypes = [ctypes.POINTER(fn.In), ctypes.POINTER(self.Out)]
        self._step.restype = ctypes.c_int
        self._reset = self.lib.symbol("biped_wbc_reset")
        self._reset.argtypes = []
        self._reset.restype = None
        self._ik_fn = self.lib.functions["ik_qp"]
        self.IKOut = self.lib.struct("biped_ik_out")
        self._ik_step = self.lib.symbol("biped_ik_step")
        self._ik_step.argtypes = [ctypes.POINTER(self._ik_fn.In), ctypes.POINTER(self.IKOut)]
        self._ik_step.restype = ctypes.c_int
        self.servo = self.lib.functions["joint_servo"]
        self._state: dict[str, slice] = {}
        k = 0
        for name, n in STATE_LAYOUT:
            self._state[name] = slice(k, k + n)
            k += n
        self.tau = np.zeros(self.nj)
        self.reset()

    def reset(self) -> None:
        self._reset()
        self.tau = np.zeros(self.nj)

    def ik(self, q_d: np.ndarray, ref: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """One IK tick: (status, next planned configuration, planned velocities)."""
        inp = self._ik_fn.In()
        self._ik_fn.pack(inp, self._ik_fn.inputs, {"q_d": q_d, "ref": ref})
        out = self.IKOut()
        status = self._ik_step(ctypes.byref(inp), ctypes.byref(out))
        return int(status), np.array(out.q_d, dtype=float), np.array(out.v_d, dtype=float)

    def step(self, q: np.ndarray, v: np.ndarray, ref: np.ndarray) -> Tick:
        inp = self._fn.In()
        self.last_inputs = {"q": q, "v": v, "ref": ref, "tau_prev": self.tau}
        self._fn.pack(inp, self._fn.inputs, self.last_inputs)
        out = self.Out()
        t0 = time.perf_counter_ns()
        status = self._step(ctypes.byref(inp), ctypes.byref(out))
        wall = (time.perf_counter_ns() - t0) / 1e3
        self.tau = np.array(out.tau, dtype=float)
        st = np.array(out.state, dtype=float)
        x = np.array(out.x, dtype=float)
        com, com_vel, dcm = (st[self._state[k]] for k in ("com", "com_vel", "dcm"))
        return Tick(
            int(status), self.tau.copy(), x, int(out.qp_status), int(out.qp_iterations), com, com_vel, dcm, wall
        )
