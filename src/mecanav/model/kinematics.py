"""Mecanum kinematics (paper Eqs. 1-4), batch-first.

Frames: world o-X0Y0, body O-XY (X forward, Y left). Pose q = (x, y, theta) in the world frame;
body twist V_r = (vx, vy, omega). Wheel order FL, FR, RL, RR.
"""

from __future__ import annotations

import numpy as np

from mecanav.model.params import RobotParams

NULL_WHEEL_DIRECTION = np.array([1.0, 1.0, -1.0, -1.0]) / 2.0
"""Unit wheel-speed (and torque) direction that produces no body motion."""


def j0(params: RobotParams) -> np.ndarray:
    """J0 of Eq. 2 without the 1/r factor, shape (4, 3): wheel speeds = (1/r) J0 V_r."""
    L = params.lever_m
    return np.array([[1.0, -1.0, -L], [1.0, 1.0, L], [1.0, 1.0, -L], [1.0, -1.0, L]])


def j0_pinv(params: RobotParams) -> np.ndarray:
    """Left inverse of J0, shape (3, 4): J0⁺ J0 = I₃ (so J⁺ = r J0⁺, Eq. 3)."""
    L = params.lever_m
    return 0.25 * np.array(
        [[1.0, 1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], [-1 / L, 1 / L, -1 / L, 1 / L]]
    )


def rotation(theta: np.ndarray) -> np.ndarray:
    """Body-to-world rotation of Eq. 1 for twists, shape (N, 3, 3)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros((*theta.shape, 3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out


def body_to_world(twist_body: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """World velocity q̇ (N, 3) from body twist V_r (N, 3) at headings theta (N,) (Eq. 1)."""
    c, s = np.cos(theta), np.sin(theta)
    vx, vy = twist_body[..., 0], twist_body[..., 1]
    return np.stack([c * vx - s * vy, s * vx + c * vy, twist_body[..., 2]], axis=-1)


def world_to_body(qdot: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Body twist V_r = Rᵀ(theta) q̇, shapes (N, 3) and (N,)."""
    c, s = np.cos(theta), np.sin(theta)
    xd, yd = qdot[..., 0], qdot[..., 1]
    return np.stack([c * xd + s * yd, -s * xd + c * yd, qdot[..., 2]], axis=-1)


def rows_times(a: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``a @ m.T`` for rows ``a`` (..., K) and a matrix ``m`` (J, K), each row's sums taken
    in one fixed order, so that a row's result never depends on how many rows there are (a
    BLAS product may add in another order for another row count)."""
    out = a[..., 0:1] * m[:, 0]
    for k in range(1, m.shape[1]):
        out = out + a[..., k : k + 1] * m[:, k]
    return out


def inverse_kinematics(twist_body: np.ndarray, params: RobotParams) -> np.ndarray:
    """Wheel speeds [rad/s] (N, 4) from the body twist (N, 3) (Eq. 2)."""
    return rows_times(np.asarray(twist_body, dtype=float), j0(params)) / params.wheel_radius_m


def forward_kinematics(wheel_speeds: np.ndarray, params: RobotParams) -> np.ndarray:
    """Body twist (N, 3) from wheel speeds [rad/s] (N, 4) with the pseudo-inverse (Eq. 3)."""
    return params.wheel_radius_m * rows_times(
        np.asarray(wheel_speeds, dtype=float), j0_pinv(params)
    )


def forward_kinematics_world(
    wheel_speeds: np.ndarray, theta: np.ndarray, params: RobotParams
) -> np.ndarray:
    """World velocity q̇ (N, 3) from wheel speeds (N, 4) and headings (N,) (Eq. 4)."""
    return body_to_world(forward_kinematics(wheel_speeds, params), theta)


def wheel_speeds_from_world(qdot: np.ndarray, theta: np.ndarray, params: RobotParams) -> np.ndarray:
    """Wheel speeds (N, 4) that realize world velocity q̇ (N, 3) at headings theta (N,)."""
    return inverse_kinematics(world_to_body(qdot, theta), params)


def consistency_residual(wheel_speeds: np.ndarray) -> np.ndarray:
    """φ̇1 + φ̇2 - φ̇3 - φ̇4, zero for wheel speeds a rigid body can produce, shape (N,)."""
    return wheel_speeds[..., 0] + wheel_speeds[..., 1] - wheel_speeds[..., 2] - wheel_speeds[..., 3]


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)
