"""Wheel fault detection from the tracking residual, and torque reallocation over the wheels left.

**Allocation.** Wheel torques tau (4,) produce the body-frame generalized force
(1/r) J0ᵀ tau (force x, force y, yaw moment). With wheel effectiveness eta (1 healthy, 0 dead,
a fraction slipping) the wheels deliver (1/r) J0ᵀ diag(eta) tau, and the smallest torques that
deliver the force Q the controller asked for are

    tau = r diag(eta) J0 G⁻¹ Q,   G = J0ᵀ diag(eta²) J0,

which for eta = 1 is the controller's own minimum-norm allocation. With Q = (1/r) J0ᵀ tau_c
from the controller's torques tau_c this is tau = diag(eta) J0 G⁻¹ J0ᵀ tau_c, then scaled
like the controller's saturation so that no torque exceeds the stall torque.

**Rank.** Any three rows of J0 = [[1, -1, -L], [1, 1, L], [1, 1, -L], [1, -1, L]] are
independent (each 3x3 minor has determinant ±4L), so with one wheel dead the other three still
span the three degrees of freedom of the plane: the base stays fully actuated, only weaker
(each remaining wheel may need up to twice its torque). With two wheels dead, two rows span a
plane: one direction of body motion can no longer be commanded (:func:`lost_direction`), the
base is under-actuated and tracking fails wherever the reference needs that direction.

**Detection.** At each tick the monitor compares the acceleration measured over the last
control period, (q̇_k - q̇_k-1) / T, with the one the model predicts for the torques commanded
(at the state midway, with the wheels' believed effectiveness). Their difference, times the
mass matrix, is the force residual. Under the hypothesis "wheel i delivers a fraction other
than believed" the residual is b_i (eta_i - eta_hat_i) p_i, with b_i wheel i's column of
(1/r) J0ᵀ and p_i its nominal delivered torque; a least-squares fit per wheel over an
exponential window gives the correction of each wheel and the fraction of the residual it
explains. A wheel's belief is corrected when its fit explains most of a residual that is a
significant part of the commanded force, and the correction is large enough; below
``dead_below`` the wheel counts as dead and gets no torque (a dead wheel gets no torque and so
gives no more evidence: it stays marked dead for the rest of the run). The fault-free residual
is only the model's midpoint error, far below the thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mecanav.bounds import bounded, check_bounds
from mecanav.model import dynamics
from mecanav.model.kinematics import j0
from mecanav.model.params import RobotParams


@dataclass(frozen=True)
class ReallocationOptions:
    """The ``[controller.reallocation]`` table: wheel fault detection and reallocation."""

    enabled: bool = True
    """Watch the residual and reallocate torque away from failed wheels."""
    window_s: float = bounded(0.1, "[0.001, 10]", "s")
    """Time constant of the exponential window of the residual fit [s]."""
    min_samples: int = bounded(3, "[1, 1000]")
    """Ticks of evidence needed (since the last correction) before a wheel is corrected."""
    min_change: float = bounded(0.3, "(0, 1]")
    """Smallest change of a wheel's effectiveness acted upon."""
    min_fit: float = bounded(0.9, "(0, 1]")
    """Fraction of the residual one wheel must explain."""
    min_residual: float = bounded(0.1, "[0, 10]")
    """Residual force, relative to the commanded force, below which nothing is done."""
    residual_floor_n: float = bounded(0.05, "[0, 1000]", "N")
    """Absolute residual force below which nothing is done [N]."""
    dead_below: float = bounded(0.1, "[0, 1)")
    """Effectiveness below which a wheel counts as dead and gets no torque."""

    def __post_init__(self) -> None:
        check_bounds(self)


def wheel_rows(params: RobotParams) -> np.ndarray:
    """J0 (4, 3): row i maps the body twist to wheel i's speed times r."""
    return j0(params)


def allocation_rank(params: RobotParams, healthy: np.ndarray) -> int:
    """Rank of the force map of the wheels marked healthy (3 = fully actuated).

    Args:
        params: Robot geometry.
        healthy: (4,) bool, the wheels that still deliver torque.
    """
    rows = wheel_rows(params)[np.asarray(healthy, dtype=bool)]
    return int(np.linalg.matrix_rank(rows)) if rows.size else 0


def lost_direction(params: RobotParams, healthy: np.ndarray) -> np.ndarray | None:
    """Unit body-frame twist direction (vx, vy, omega) the healthy wheels cannot drive, or
    None when they span all three degrees of freedom (only the first such direction when
    more than one is lost)."""
    rows = wheel_rows(params)[np.asarray(healthy, dtype=bool)]
    if rows.shape[0] and np.linalg.matrix_rank(rows) == 3:
        return None
    if rows.shape[0] == 0:
        return np.array([1.0, 0.0, 0.0])
    _, _, vt = np.linalg.svd(rows)
    return vt[-1]


def _times(a: np.ndarray, m: np.ndarray) -> np.ndarray:
    """a (n, k) times the small constant matrix m (k, j), summed in a fixed order per entry,
    so that every row's rounding is its own whatever n is."""
    out = np.zeros((a.shape[0], m.shape[1]))
    for j in range(m.shape[1]):
        for k in range(m.shape[0]):
            if m[k, j] != 0.0:
                out[:, j] += a[:, k] * m[k, j]
    return out


def _inverse3(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of symmetric 3x3 matrices g (n, 3, 3) by the adjugate, and their determinants."""
    a, b, c = g[:, 0, 0], g[:, 0, 1], g[:, 0, 2]
    d, e, f = g[:, 1, 1], g[:, 1, 2], g[:, 2, 2]
    adj = np.empty_like(g)
    adj[:, 0, 0] = d * f - e * e
    adj[:, 0, 1] = adj[:, 1, 0] = c * e - b * f
    adj[:, 0, 2] = adj[:, 2, 0] = b * e - c * d
    adj[:, 1, 1] = a * f - c * c
    adj[:, 1, 2] = adj[:, 2, 1] = b * c - a * e
    adj[:, 2, 2] = a * d - b * b
    det = a * adj[:, 0, 0] + b * adj[:, 0, 1] + c * adj[:, 0, 2]
    return adj, det


def reallocate(tau: np.ndarray, effectiveness: np.ndarray, params: RobotParams) -> np.ndarray:
    """Torques (n, 4) that deliver what ``tau`` (n, 4) would on healthy wheels, given each
    wheel's effectiveness (n, 4), within the stall torque.

    Rows whose effective wheels no longer span the plane (two or more dead) get the
    least-squares best effort through the pseudo-inverse.
    """
    rows = wheel_rows(params)
    eta = effectiveness
    # G = J0ᵀ diag(eta²) J0, written out per entry so that every row's rounding is its own
    w = eta * eta
    g = np.empty((tau.shape[0], 3, 3))
    for i in range(3):
        for k in range(i, 3):
            g[:, i, k] = g[:, k, i] = _times(w, (rows[:, i] * rows[:, k])[:, None])[:, 0]
    q = _times(tau, rows)  # J0ᵀ tau, (n, 3)
    adj, det = _inverse3(g)
    scale = np.max(np.abs(g.reshape(-1, 9)), axis=1) ** 3
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-300)
    x = np.empty_like(q)
    safe = np.where(ok, det, 1.0)
    for i in range(3):
        x[:, i] = (adj[:, i, 0] * q[:, 0] + adj[:, i, 1] * q[:, 1] + adj[:, i, 2] * q[:, 2]) / safe
    if not ok.all():
        bad = np.flatnonzero(~ok)
        x[bad] = np.einsum("nij,nj->ni", np.linalg.pinv(g[bad]), q[bad])
    out = eta * _times(x, rows.T)
    peak = np.max(np.abs(out), axis=1, keepdims=True)
    limit = params.max_wheel_torque_nm
    return out * np.minimum(1.0, limit / np.maximum(peak, 1e-12))


def _square_norm(v: np.ndarray) -> np.ndarray:
    """|v|² of each row of v (n, 3)."""
    return v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2]


@dataclass(frozen=True)
class MonitorState:
    """What the wheel monitor carries from tick to tick (arrays over N worlds)."""

    effectiveness: np.ndarray
    """(N, 4) believed effectiveness of each wheel (1 healthy, 0 dead)."""
    prev_state: np.ndarray | None
    """(N, 6) state at the previous tick (None before the first)."""
    prev_tau: np.ndarray | None
    """(N, 4) torques commanded at the previous tick."""
    s_gg: np.ndarray
    """(N, 4) windowed sum of p_i² (the fit's regressor energy, without |b_i|²)."""
    s_gd: np.ndarray
    """(N, 4) windowed sum of p_i b_i·residual."""
    s_dd: np.ndarray
    """(N,) windowed sum of |residual|²."""
    s_qq: np.ndarray
    """(N,) windowed sum of |commanded force|²."""
    samples: np.ndarray
    """(N,) ticks since the last correction."""
    detected_s: np.ndarray
    """(N, 4) time of each wheel's first correction [s] (NaN: never)."""


class WheelMonitor:
    """Detects failed wheels from the tracking residual and reallocates torque away from them."""

    def __init__(
        self,
        options: ReallocationOptions,
        params: RobotParams,
        period_s: float,
        compiled: bool = True,
    ) -> None:
        """Options, robot and control period [s] of the run; ``compiled`` observes with the
        numba kernel of :mod:`mecanav.control.reallocation_compiled` (False: the numpy
        reference)."""
        self.options, self.params, self.period_s = options, params, period_s
        self.compiled = compiled
        o = options
        self.kernel_options = np.array(
            [o.min_samples, o.min_change, o.min_fit, o.min_residual, o.residual_floor_n,
             o.dead_below],
            dtype=np.float64,
        )  # fmt: skip
        """The thresholds in the order the compiled kernel reads them."""
        self.decay = float(np.exp(-period_s / options.window_s))
        rows = wheel_rows(params)
        self.b2 = float(rows[0] @ rows[0]) / params.wheel_radius_m**2
        """|b_i|², the same for every wheel."""
        self._kernel: tuple | None = None
        """The compiled observation, its input conversion, the robot's constants and m̄."""

    def fused(self) -> tuple[float, float, float, float, np.ndarray] | None:
        """(control period [s], window factor per tick, |b_i|², m̄ [kg], thresholds): what a
        kernel running the compiled observation in a loop of its own reads
        (:mod:`mecanav.control.actuation`); None when the monitor observes on numpy."""
        if not self.compiled:
            return None
        return (
            float(self.period_s), self.decay, self.b2, float(self.params.mass_bar_kg),
            self.kernel_options,
        )  # fmt: skip

    def init(self, n_worlds: int) -> MonitorState:
        """Every wheel healthy, no evidence yet."""
        z4, z1 = np.zeros((n_worlds, 4)), np.zeros(n_worlds)
        return MonitorState(
            effectiveness=np.ones((n_worlds, 4)),
            prev_state=None,
            prev_tau=None,
            s_gg=z4,
            s_gd=z4.copy(),
            s_dd=z1,
            s_qq=z1.copy(),
            samples=np.zeros(n_worlds, dtype=np.int64),
            detected_s=np.full((n_worlds, 4), np.nan),
        )

    def step(
        self, ms: MonitorState, state: np.ndarray, tau: np.ndarray, t_s: float
    ) -> tuple[MonitorState, np.ndarray]:
        """Update the belief from the last period, then reallocate this tick's torques.

        Args:
            ms: Monitor state.
            state: (N, 6) state now.
            tau: (N, 4) the controller's torques for this tick.
            t_s: Time now [s].

        Returns:
            (new monitor state, torques to command (N, 4)).
        """
        if ms.prev_state is not None and self.compiled:
            eta, s_gg, s_gd, s_dd, s_qq, samples, detected = self._observe_compiled(ms, state, t_s)
        else:
            if ms.prev_state is not None:
                ms = self._observe(ms, state, t_s)
            eta, s_gg, s_gd, s_dd, s_qq = ms.effectiveness, ms.s_gg, ms.s_gd, ms.s_dd, ms.s_qq
            samples, detected = ms.samples, ms.detected_s
        low = eta < 1.0
        if low.any():  # (one reduction on the common path: every wheel believed healthy)
            degraded = np.flatnonzero(low.any(axis=1))
            tau = tau.copy()
            tau[degraded] = reallocate(tau[degraded], eta[degraded], self.params)
        return MonitorState(
            eta, state.copy(), tau, s_gg, s_gd, s_dd, s_qq, samples, detected
        ), tau  # fmt: skip

    def _residual(
        self, ms: MonitorState, state: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(body-frame force residual (N, 3), nominal delivered torques p (N, 4), commanded
        body force (N, 3)) over the last period."""
        p, s0, tau = self.params, ms.prev_state, ms.prev_tau
        mid = 0.5 * (s0 + state)
        eta = ms.effectiveness
        predicted = dynamics.accelerations(mid, eta * tau, p)
        measured = (state[:, 3:] - s0[:, 3:]) / self.period_s
        force = dynamics.mass_times(mid[:, 2], measured - predicted, p)
        c, s = np.cos(mid[:, 2]), np.sin(mid[:, 2])
        body = np.empty_like(force)
        body[:, 0] = c * force[:, 0] + s * force[:, 1]
        body[:, 1] = c * force[:, 1] - s * force[:, 0]
        body[:, 2] = force[:, 2]
        delivered = dynamics.applied_torque(mid, tau, p)
        rows = wheel_rows(p) / p.wheel_radius_m
        command = _times(eta * delivered, rows)
        return body, delivered, command

    def _observe_compiled(
        self, ms: MonitorState, state: np.ndarray, t_s: float
    ) -> tuple[np.ndarray, ...]:
        """:meth:`_observe` by the numba kernel, on copies of the state's arrays: the new
        (effectiveness, s_gg, s_gd, s_dd, s_qq, samples, detected_s)."""
        if self._kernel is None:  # numba loads only when a compiled monitor first observes
            from mecanav.control import reallocation_compiled as kc
            from mecanav.model import compiled as dyn

            self._kernel = (
                kc.observe_kernel, dyn.kernel_array, dyn.constants(self.params),
                float(self.params.mass_bar_kg),
            )  # fmt: skip
        observe_kernel, kernel_array, constants, mass_bar_kg = self._kernel
        out = (
            ms.effectiveness.copy(), ms.s_gg.copy(), ms.s_gd.copy(), ms.s_dd.copy(),
            ms.s_qq.copy(), ms.samples.copy(), ms.detected_s.copy(),
        )  # fmt: skip
        observe_kernel(
            kernel_array(ms.prev_state, 6), kernel_array(state, 6),
            kernel_array(ms.prev_tau, 4), *out, float(t_s), float(self.period_s),
            self.decay, self.b2, mass_bar_kg, self.kernel_options,
            constants,
        )  # fmt: skip
        return out

    def _observe(self, ms: MonitorState, state: np.ndarray, t_s: float) -> MonitorState:
        """Accumulate the last period's residual and correct the wheels it points at."""
        o, lam = self.options, self.decay
        body, delivered, command = self._residual(ms, state)
        rows = wheel_rows(self.params) / self.params.wheel_radius_m
        proj = _times(body, rows.T)  # b_i · residual, (N, 4)
        s_gg = lam * ms.s_gg + delivered * delivered
        s_gd = lam * ms.s_gd + delivered * proj
        s_dd = lam * ms.s_dd + _square_norm(body)
        s_qq = lam * ms.s_qq + _square_norm(command)
        samples = ms.samples + 1
        energy = self.b2 * s_gg
        with np.errstate(divide="ignore", invalid="ignore"):
            change = np.where(energy > 0, s_gd / (self.b2 * np.where(energy > 0, s_gg, 1.0)), 0.0)
            fit = np.where(
                (energy > 0) & (s_dd[:, None] > 0),
                s_gd * s_gd / np.maximum(energy * s_dd[:, None], 1e-300),
                0.0,
            )
        best = np.argmax(fit, axis=1)
        n = np.arange(state.shape[0])
        eta = ms.effectiveness
        floor = o.residual_floor_n**2 * (1 - lam**samples) / (1 - lam)
        act = (
            (samples >= o.min_samples)
            & (s_dd > o.min_residual**2 * s_qq)
            & (s_dd > floor)
            & (fit[n, best] >= o.min_fit)
            & (np.abs(change[n, best]) >= o.min_change)
            & (eta[n, best] > 0.0)
        )
        if not act.any():
            return replace(ms, s_gg=s_gg, s_gd=s_gd, s_dd=s_dd, s_qq=s_qq, samples=samples)
        w, i = np.flatnonzero(act), best[act]
        eta = eta.copy()
        new = np.clip(eta[w, i] + change[w, i], 0.0, 1.0)
        eta[w, i] = np.where(new < o.dead_below, 0.0, new)
        detected = ms.detected_s.copy()
        first = np.isnan(detected[w, i])
        detected[w[first], i[first]] = t_s
        for arr in (s_gg, s_gd):
            arr[w] = 0.0
        s_dd, s_qq = np.where(act, 0.0, s_dd), np.where(act, 0.0, s_qq)
        samples = np.where(act, 0, samples)
        return replace(
            ms,
            effectiveness=eta,
            s_gg=s_gg,
            s_gd=s_gd,
            s_dd=s_dd,
            s_qq=s_qq,
            samples=samples,
            detected_s=detected,
        )
