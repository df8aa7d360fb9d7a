"""Wheel odometry: dead reckoning of the robot pose from measured wheel speeds (paper Eq. 4).

The trackers place every sonar reading with a robot pose; ``[perception] pose_source`` says
which one:

- ``"true"`` (default): the simulator's true pose. Obstacle positions are then wrong only by
  the sonar's own errors; this isolates perception from localization.
- ``"odometry"``: the pose integrated here from wheel-encoder speeds, optionally corrupted by
  white noise of standard deviation ``encoder_noise_std_rad_s`` per wheel and tick
  (:func:`encoder_noise`). The estimate starts at the true initial pose and drifts without bound,
  so obstacle centres inherit the drift. Noise-free encoders on a rigid, non-slipping robot
  reproduce the true pose to rounding, because :func:`odometry_step` integrates a constant twist
  exactly.

Over one step of dt the body twist V_r = J⁺ φ̇ (Eq. 3) is held constant and the pose moves
along the exact arc: Δθ = ω dt and, in the world frame,
Δ(x, y) = R(θ) [[sinc, -cosc], [cosc, sinc]] (vx, vy) dt with sinc = sin(ω dt)/(ω dt) and
cosc = (1 - cos(ω dt))/(ω dt), both evaluated without cancellation for small ω dt.
"""

from __future__ import annotations

import numpy as np

from mecanav.model.kinematics import forward_kinematics, wrap_angle
from mecanav.model.params import RobotParams
from mecanav.sensing import noise

ENCODER_NOISE_STREAM = 0x454E43
"""Counter-based noise stream of the wheel-encoder noise (see :mod:`mecanav.sensing.noise`)."""


def arc_factors(angle_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin a / a, (1 - cos a) / a) for angles a, exact at and near a = 0."""
    a = np.asarray(angle_rad, dtype=float)
    sinc = np.sinc(a / np.pi)
    cosc = np.sin(0.5 * a) * np.sinc(a / (2.0 * np.pi))
    return sinc, cosc


def odometry_step(
    pose_est: np.ndarray, wheel_speeds_measured: np.ndarray, dt_s: float, params: RobotParams
) -> np.ndarray:
    """Advance pose estimates by one step of measured wheel speeds along the exact arc.

    Args:
        pose_est: (N, 3) estimated pose (x, y, theta) [m, m, rad].
        wheel_speeds_measured: (N, 4) measured wheel speeds FL, FR, RL, RR [rad/s], held over
            the step.
        dt_s: Step length [s].
        params: Robot geometry (wheel radius, half wheelbase and track).

    Returns:
        (N, 3) pose estimates at the end of the step, heading wrapped to (-pi, pi].
    """
    pose = np.asarray(pose_est, dtype=float)
    twist = forward_kinematics(np.asarray(wheel_speeds_measured, dtype=float), params)
    vx, vy, omega = twist[:, 0] * dt_s, twist[:, 1] * dt_s, twist[:, 2] * dt_s
    sinc, cosc = arc_factors(omega)
    dx_body = sinc * vx - cosc * vy
    dy_body = cosc * vx + sinc * vy
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    return np.stack(
        [
            pose[:, 0] + c * dx_body - s * dy_body,
            pose[:, 1] + s * dx_body + c * dy_body,
            wrap_angle(pose[:, 2] + omega),
        ],
        axis=-1,
    )


def encoder_noise(
    wheel_speeds: np.ndarray, std_rad_s: float, seeds: np.ndarray, counter: int
) -> np.ndarray:
    """Wheel speeds as the encoders report them: true speeds plus white Gaussian noise.

    The noise of world i depends only on ``seeds[i]`` and ``counter`` (counter-based draws of
    :mod:`mecanav.sensing.noise`, stream :data:`ENCODER_NOISE_STREAM`), never on the batch.

    Args:
        wheel_speeds: (N, 4) true wheel speeds [rad/s].
        std_rad_s: Noise standard deviation per wheel and reading [rad/s]; 0 returns a copy.
        seeds: (N,) non-negative integer seeds, one per world.
        counter: Draw counter, e.g. the control tick; use a new value for every reading.

    Returns:
        (N, 4) measured wheel speeds [rad/s].
    """
    speeds = np.asarray(wheel_speeds, dtype=float)
    if std_rad_s < 0:
        raise ValueError(f"std_rad_s: must be >= 0 (got {std_rad_s})")
    if std_rad_s == 0:
        return speeds.copy()
    z = noise.normal(seeds, counter, speeds.shape[1:], stream=ENCODER_NOISE_STREAM)
    return speeds + std_rad_s * z
