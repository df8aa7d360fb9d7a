"""One tick's actuation — control law, wheel monitor, RK4 — as one compiled call.

The simulator's decide phase computes the torques (the controller), lets the wheel monitor
observe the last period and reallocate them (:class:`mecanav.control.reallocation.WheelMonitor`),
and its integrate phase advances the dynamics with them. Each of the three has its own kernel;
:class:`Actuation` calls the three row functions from one kernel
(:mod:`mecanav.control.actuation_compiled`) and hands back the same numbers: the torques, the
monitor's new state and the state at the next tick, with its finiteness checked.

The protocol: a controller that offers ``law_constants()`` (the compiled backstepping law's
constant vector, None when it runs on numpy) and a wheel monitor that offers ``fused()`` (its
constants, None when it observes on numpy) can be fused; :func:`fuse` returns None for anything
else, and the simulator then runs the three stages as before. When a wheel is believed
degraded the reallocation runs in numpy, as in :meth:`WheelMonitor.step`, and the simulator
integrates that tick itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.control.reallocation import MonitorState, WheelMonitor, reallocate
from mecanav.model.params import RobotParams
from mecanav.types import Reference

F8 = np.dtype(np.float64)


def _ready(n: int, width: int, *arrays: np.ndarray) -> bool:
    """Whether every array is already the kernel's writable C-contiguous float64 (N, width)."""
    shape = (n, width)
    for a in arrays:
        if a.shape != shape or (a.dtype is not F8 and a.dtype != F8):
            return False  # (numba's arrays carry dtype objects of their own: `is` alone fails)
        flags = a.flags
        if not (flags.c_contiguous and flags.writeable):
            return False
    return True


class Actuation:
    """The fused controller, wheel monitor and RK4 of a run (built by :func:`fuse`)."""

    def __init__(
        self,
        law: np.ndarray,
        monitor: WheelMonitor | None,
        params: RobotParams,
        dt_s: float,
        substeps: int,
    ) -> None:
        """The law's constants, the monitor (None: none), the robot, RK4 step [s] and steps
        per tick."""
        from mecanav.control import actuation_compiled as kc
        from mecanav.control.compiled import _rows
        from mecanav.model import compiled as dyn

        self.kc, self._rows, self.kernel_array = kc, _rows, dyn.kernel_array
        self.law, self.monitor, self.params = law, monitor, params
        fused = monitor.fused() if monitor is not None else None
        self.consts = fused if fused is not None else (1.0, 0.0, 0.0, 0.0, np.zeros(6))
        self.k, self.dt_s, self.substeps = dyn.constants(params), float(dt_s), int(substeps)
        self._last: tuple[Any, np.ndarray, np.ndarray] | None = None
        """(the monitor state last returned, its block, its evidence counts)."""
        self._blank: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _packed(self, ms: MonitorState | None, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's (block, evidence counts) of monitor state ``ms``."""
        last = self._last
        if last is not None and last[0] is ms:
            return last[1], last[2]
        kc = self.kc
        if ms is None:
            if n not in self._blank:
                self._blank[n] = (np.zeros((n, kc.W)), np.zeros(n, dtype=np.int64))
            return self._blank[n]
        block = np.zeros((n, kc.W))
        if ms.prev_state is not None:
            block[:, kc.STATE : kc.TAU] = ms.prev_state
            block[:, kc.TAU : kc.ETA] = ms.prev_tau
        block[:, kc.ETA : kc.GG] = ms.effectiveness
        block[:, kc.GG : kc.GD], block[:, kc.GD : kc.DD] = ms.s_gg, ms.s_gd
        block[:, kc.DD], block[:, kc.QQ] = ms.s_dd, ms.s_qq
        block[:, kc.DET : kc.W] = ms.detected_s
        return block, np.array(ms.samples, dtype=np.int64)

    def step(
        self, ms: MonitorState | None, state: np.ndarray, ref: Reference, t_s: float
    ) -> tuple[MonitorState | None, np.ndarray, np.ndarray | None, bool]:
        """One tick from state (N, 6) toward reference ``ref`` at time t_s [s].

        Args:
            ms: The monitor's state (None without a monitor).
            state: (N, 6) states now.
            ref: This tick's reference (N, 3) rows.
            t_s: Time now [s].

        Returns:
            (the monitor's new state, the torques to command (N, 4) [N m], the states one
            control period later (None: a wheel is believed degraded, the caller integrates
            the reallocated torques), whether those states are all finite).
        """
        n = state.shape[0]
        if not _ready(n, 6, state):
            state = self.kernel_array(state, 6)
        pose, vel, acc = ref.pose, ref.velocity, ref.acceleration
        if not _ready(n, 3, pose, vel, acc):
            pose, vel, acc = self._rows(pose, n), self._rows(vel, n), self._rows(acc, n)
        old, old_samples = self._packed(ms, n)
        observe = ms is not None and ms.prev_state is not None
        period, decay, b2, mass, opts = self.consts
        kc = self.kc
        block, samples, nxt, status = kc.act_kernel(
            state, pose, vel, acc, self.law, old, old_samples, observe, ms is not None, t_s,
            period, decay, b2, mass, opts, self.k, self.dt_s, self.substeps,
        )  # fmt: skip
        tau = block[:, kc.TAU : kc.ETA]
        if status == kc.REALLOCATE:  # as WheelMonitor.step does, on the degraded worlds
            eta = block[:, kc.ETA : kc.GG]
            degraded = np.flatnonzero((eta < 1.0).any(axis=1))
            tau[degraded] = reallocate(tau[degraded], eta[degraded], self.params)
        if ms is None:
            new = None
        else:
            new = MonitorState(
                block[:, kc.ETA : kc.GG], block[:, kc.STATE : kc.TAU], tau,
                block[:, kc.GG : kc.GD], block[:, kc.GD : kc.DD], block[:, kc.DD],
                block[:, kc.QQ], samples, block[:, kc.DET : kc.W],
            )  # fmt: skip
            self._last = (new, block, samples)
        if status == kc.REALLOCATE:
            return new, tau, None, True
        return new, tau, nxt, status == kc.OK


def fuse(
    controller: Any,
    monitor: WheelMonitor | None,
    params: RobotParams,
    dt_s: float,
    substeps: int,
) -> Actuation | None:
    """The fused actuation of ``controller`` and ``monitor``, or None when either has no
    compiled kernel to fuse (the simulator then runs them one after another)."""
    law = getattr(controller, "law_constants", None)
    g = law() if law is not None else None
    if g is None:
        return None
    if monitor is not None and monitor.fused() is None:
        return None
    return Actuation(g, monitor, params, dt_s, substeps)
