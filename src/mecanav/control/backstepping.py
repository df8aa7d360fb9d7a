"""Backstepping trajectory tracking through the dynamics (paper Eqs. 12-18, corrected).

The paper defines e1 = q_d - q (Eq. 13) and then chooses u1 = q̇_d - e1 (Eq. 17), which gives
ė1 = +e1, an unstable error. The sign is corrected here: written with e = q - q_d,

1. alpha = q̇_d - K1 e,  e2 = q̇ - alpha, so ė = -K1 e + e2;  alphȧ = q̈_d - K1 (q̇ - q̇_d);
2. V = ½ eᵀe + ½ e2ᵀ M e2;
3. Q = M alphȧ + C alpha + F(q̇) - e - K2 e2 gives V̇ = -eᵀK1e - e2ᵀK2e2 < 0;
4. tau = r B diag(1/4, 1/4, 1/(4L²)) Q, the minimum-norm wheel torques for Q.

The heading error is wrapped to (-pi, pi]. Torques are saturated by scaling all four together
(which keeps the direction of the generalized force), so the guarantee is local.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.bounds import bounded, check_bounds
from mecanav.model import dynamics
from mecanav.model.kinematics import wrap_angle
from mecanav.model.params import RobotParams
from mecanav.types import Reference


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of the backstepping law (diagonal K1 and K2)."""

    k1_xy_1_s: float = bounded(4.0, "(0, 1000]", "1/s")
    """K1 for x and y [1/s]: bandwidth of the kinematic (position) loop."""
    k1_theta_1_s: float = bounded(4.0, "(0, 1000]", "1/s")
    """K1 for the heading [1/s]."""
    k2_xy_n_s_m: float = bounded(120.0, "(0, 1000000]", "N s/m")
    """K2 for x and y [N s/m]: damping of the velocity error."""
    k2_theta_nm_s_rad: float = bounded(4.0, "(0, 1000000]", "N m s/rad")
    """K2 for the heading [N m s/rad]."""
    saturate: bool = True
    """Scale the four torques together so none exceeds the stall torque."""

    def __post_init__(self) -> None:
        for name in ("k1_xy_1_s", "k1_theta_1_s", "k2_xy_n_s_m", "k2_theta_nm_s_rad"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0 (got {value})")
        check_bounds(self)

    @property
    def k1(self) -> np.ndarray:
        """Diagonal of K1, shape (3,)."""
        return np.array([self.k1_xy_1_s, self.k1_xy_1_s, self.k1_theta_1_s])

    @property
    def k2(self) -> np.ndarray:
        """Diagonal of K2, shape (3,)."""
        return np.array([self.k2_xy_n_s_m, self.k2_xy_n_s_m, self.k2_theta_nm_s_rad])


def tracking_error(state: np.ndarray, pose_ref: np.ndarray) -> np.ndarray:
    """e = q - q_d with the heading error wrapped to (-pi, pi], shape (N, 3)."""
    e = state[:, :3] - pose_ref
    e[:, 2] = wrap_angle(e[:, 2])
    return e


def generalized_command(
    state: np.ndarray, ref: Reference, gains: BacksteppingGains, params: RobotParams
) -> np.ndarray:
    """The backstepping generalized force Q (N, 3) of step 3 above."""
    k1, k2 = gains.k1, gains.k2
    qd = state[:, 3:]
    e = tracking_error(state, ref.pose)
    alpha = ref.velocity - k1 * e
    e2 = qd - alpha
    alpha_dot = ref.acceleration - k1 * (qd - ref.velocity)
    Q = dynamics.mass_times(state[:, 2], alpha_dot, params) - e - k2 * e2
    Q += dynamics.generalized_force(
        state[:, 2], dynamics.friction_torque(dynamics.wheel_speeds(state, params), params), params
    )
    if params.com_offset_x_m or params.com_offset_y_m:
        Q += dynamics.coriolis_times(state, alpha, params)
    return Q


def saturate_uniform(tau: np.ndarray, limit: float) -> np.ndarray:
    """Scale each row of tau (N, 4) so that max |tau| <= limit, keeping its direction."""
    peak = np.max(np.abs(tau), axis=1, keepdims=True)
    return tau * np.minimum(1.0, limit / np.maximum(peak, 1e-12))


def backstepping_torque(
    state: np.ndarray, ref: Reference, gains: BacksteppingGains, params: RobotParams
) -> np.ndarray:
    """Wheel torques [N m] (N, 4) that track ``ref`` from ``state`` (N, 6)."""
    tau = dynamics.min_norm_torque(
        state[:, 2], generalized_command(state, ref, gains, params), params
    )
    if gains.saturate:
        tau = saturate_uniform(tau, params.max_wheel_torque_nm)
    return tau


def lyapunov(
    state: np.ndarray, ref: Reference, gains: BacksteppingGains, params: RobotParams
) -> np.ndarray:
    """V = ½ eᵀe + ½ e2ᵀ M e2, shape (N,)."""
    e = tracking_error(state, ref.pose)
    e2 = state[:, 3:] - (ref.velocity - gains.k1 * e)
    return 0.5 * np.sum(e * e, axis=1) + 0.5 * np.sum(
        e2 * dynamics.mass_times(state[:, 2], e2, params), axis=1
    )
