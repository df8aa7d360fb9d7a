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
from mecanav.threads import SHORT_MIN_WORLDS, spans
from mecanav.two_sets import TwoSets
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
        period, decay, b2, mass, opts = self.consts
        self.cblock = kc.constant_block(law, period, decay, b2, mass, opts, self.k, self.dt_s)
        """The kernel's constants in one array (:func:`actuation_compiled.constant_block`)."""
        self._held: tuple[np.ndarray, np.ndarray, bool, bool] | None = None
        """(block, evidence counts, whether the monitor has a previous tick, whether there is a
        monitor) of the monitor state the next tick continues from."""
        self._returned: MonitorState | None = None
        """The monitor state :meth:`step` last returned (its block is the one held)."""
        self._sets: TwoSets[tuple[np.ndarray, ...]] = TwoSets()
        """(block, evidence counts, the block's torques and effectiveness views) the ticks
        write in turn (:class:`~mecanav.two_sets.TwoSets`)."""
        self._next: np.ndarray | None = None
        """The next states the last :meth:`tick` wrote."""
        self._ready_refs: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        """The last few references (pose, velocity, acceleration) found to be the kernel's
        arrays as they are, by the id of the pose (kept, so the id is its own)."""
        self.effectiveness: np.ndarray | None = None
        """(N, 4) the held monitor state's believed effectiveness (None without a monitor)."""

    def _pack(self, ms: MonitorState | None, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's (block, evidence counts) of monitor state ``ms`` (None: none)."""
        kc = self.kc
        block = np.zeros((n, kc.W))
        if ms is None:
            return block, np.zeros(n, dtype=np.int64)
        if ms.prev_state is not None:
            block[:, kc.STATE : kc.TAU] = ms.prev_state
            block[:, kc.TAU : kc.ETA] = ms.prev_tau
        block[:, kc.ETA : kc.GG] = ms.effectiveness
        block[:, kc.GG : kc.GD], block[:, kc.GD : kc.DD] = ms.s_gg, ms.s_gd
        block[:, kc.DD], block[:, kc.QQ] = ms.s_dd, ms.s_qq
        block[:, kc.DET : kc.W] = ms.detected_s
        return block, np.array(ms.samples, dtype=np.int64)

    def hold(self, ms: MonitorState | None, n: int) -> None:
        """Continue the next tick from monitor state ``ms`` of N worlds (None: no monitor)."""
        block, samples = self._pack(ms, n)
        self._held = (block, samples, ms is not None and ms.prev_state is not None, ms is not None)
        self.effectiveness = block[:, self.kc.ETA : self.kc.GG] if ms is not None else None

    def monitor_state(self) -> MonitorState | None:
        """The held monitor state (its fields views of the held block; None without one)."""
        assert self._held is not None, "hold() a monitor state first"
        block, samples, previous, monitored = self._held
        if not monitored:
            return None
        kc = self.kc
        return MonitorState(
            block[:, kc.ETA : kc.GG], block[:, kc.STATE : kc.TAU] if previous else None,
            block[:, kc.TAU : kc.ETA] if previous else None, block[:, kc.GG : kc.GD],
            block[:, kc.GD : kc.DD], block[:, kc.DD], block[:, kc.QQ], samples,
            block[:, kc.DET : kc.W],
        )  # fmt: skip

    def _outputs(self, n: int, state: np.ndarray, old: np.ndarray, reuse: bool) -> tuple:
        """The (block, evidence counts, the block's torques and effectiveness views, next
        states) the kernel writes: the block and counts of the tick before the last one when
        ``reuse`` and this tick continues from the last one's block (each written every other
        tick), else new ones; the next states always new (the robot state is handed to every
        component, which may keep it)."""
        written = self._sets.written
        out = self._sets.take(
            reuse and written is not None and old is written[0], lambda: self._new_set(n),
            lambda spare: len(spare[0]) == n,
        )  # fmt: skip
        return (*out, np.empty((n, 6)))

    def _new_set(self, n: int) -> tuple[np.ndarray, ...]:
        """A new (block, evidence counts, torques view, effectiveness view) of N worlds."""
        kc = self.kc
        block = np.empty((n, kc.W))
        return (
            block,
            np.empty(n, dtype=np.int64),
            block[:, kc.TAU : kc.ETA],
            block[:, kc.ETA : kc.GG],
        )

    def tick(
        self, state: np.ndarray, ref: Reference, t_s: float, reuse: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """One tick from state (N, 6) toward reference ``ref`` at time t_s [s], from the held
        monitor state, whose successor it then holds (:attr:`effectiveness` its belief).

        With ``reuse`` the torques returned and the held state's arrays are written into
        those of the tick before the last one where this tick continues from the last one:
        they hold until the next-but-one tick (False: new arrays). The next states are new.

        Returns:
            (the torques to command (N, 4) [N m], the states one control period later (None:
            a wheel is believed degraded, the caller integrates the reallocated torques),
            whether those states are all finite).
        """
        assert self._held is not None, "hold() a monitor state first"
        n = state.shape[0]
        if state is not self._next and not _ready(n, 6, state):
            state = self.kernel_array(state, 6)
        pose, vel, acc = ref.pose, ref.velocity, ref.acceleration
        kept = self._ready_refs.get(id(pose))  # (found ready before: the same three arrays)
        if kept is None or kept[0] is not pose or kept[1] is not vel or kept[2] is not acc:
            if not _ready(n, 3, pose, vel, acc):
                pose, vel, acc = self._rows(pose, n), self._rows(vel, n), self._rows(acc, n)
            else:  # (the planner's views of the blocks it writes in turn come again)
                if len(self._ready_refs) >= 4:
                    self._ready_refs.clear()
                self._ready_refs[id(pose)] = (pose, vel, acc)
        old, old_samples, previous, monitored = self._held
        kc = self.kc
        block, samples, tau, eta, nxt = self._outputs(n, state, old, reuse)
        args = (
            state, pose, vel, acc, old, old_samples, previous, monitored, t_s, self.cblock,
            self.substeps, block, samples, nxt,
        )  # fmt: skip
        n_spans = spans(n, SHORT_MIN_WORLDS)  # (over threads: the serial loop's bits)
        status = kc.act_kernel(*args) if n_spans == 1 else kc.act_kernel_threads(*args, n_spans)
        self._next = nxt
        if status == kc.REALLOCATE:  # as WheelMonitor.step does, on the degraded worlds
            degraded = np.flatnonzero((eta < 1.0).any(axis=1))
            tau[degraded] = reallocate(tau[degraded], eta[degraded], self.params)
        self._held, self._returned = (block, samples, monitored, monitored), None
        self.effectiveness = eta if monitored else None
        if status == kc.REALLOCATE:
            return tau, None, True
        return tau, nxt, status == kc.OK

    def step(
        self, ms: MonitorState | None, state: np.ndarray, ref: Reference, t_s: float
    ) -> tuple[MonitorState | None, np.ndarray, np.ndarray | None, bool]:
        """:meth:`tick` from monitor state ``ms`` (None: no monitor), as a pure function of it.

        Returns:
            (the monitor's new state, then what :meth:`tick` returns).
        """
        if ms is None or ms is not self._returned:  # (the last one returned is held already)
            self.hold(ms, state.shape[0])
        tau, nxt, finite = self.tick(state, ref, t_s, reuse=False)
        self._returned = self.monitor_state()
        return self._returned, tau, nxt, finite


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
