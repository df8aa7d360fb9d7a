"""Tests of the dead-reckoning odometry and its encoder noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.model.kinematics import inverse_kinematics
from mecanav.model.params import RobotParams
from mecanav.perception.odometry import encoder_noise, odometry_step

from .synthetic import (
    DT,
)


def arc_pose(pose0: np.ndarray, twist: np.ndarray, t: float) -> np.ndarray:
    """Exact pose after a constant body twist (vx, vy, omega) for time t."""
    x0, y0, th0 = pose0
    vx, vy, om = twist
    if abs(om) < 1e-12:
        c, s = math.cos(th0), math.sin(th0)
        return np.array([x0 + (c * vx - s * vy) * t, y0 + (s * vx + c * vy) * t, th0])
    th = th0 + om * t
    ds, dc = math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)
    x = x0 + (vx * ds + vy * dc) / om
    y = y0 + (-vx * dc + vy * ds) / om
    return np.array([x, y, (th + math.pi) % (2 * math.pi) - math.pi])


@pytest.mark.parametrize(
    "twist", [(0.3, 0.0, 0.0), (0.2, -0.1, 0.5), (0.0, 0.25, -1.2), (0.1, 0.1, 1e-9)]
)
def test_odometry_exact_arc(twist: tuple[float, float, float]) -> None:
    params = RobotParams()
    pose0 = np.array([0.5, -1.0, 2.9])
    speeds = inverse_kinematics(np.array([twist]), params)
    pose = pose0[None, :].copy()
    for _ in range(500):
        pose = odometry_step(pose, speeds, DT, params)
    truth = arc_pose(pose0, np.array(twist), 500 * DT)
    np.testing.assert_allclose(pose[0, :2], truth[:2], atol=1e-9)
    dth = (pose[0, 2] - truth[2] + math.pi) % (2 * math.pi) - math.pi
    assert abs(dth) < 1e-9


def test_odometry_with_noise_drifts_and_is_batch_independent() -> None:
    params = RobotParams()
    twist = np.array([[0.28, 0.0, 0.2]])
    speeds = np.repeat(inverse_kinematics(twist, params), 3, axis=0)
    seeds = np.array([1, 2, 3])
    est, exact = np.zeros((3, 3)), np.zeros((3, 3))
    for k in range(1000):
        measured = encoder_noise(speeds, 0.5, seeds, k)
        np.testing.assert_array_equal(measured[1:2], encoder_noise(speeds[1:2], 0.5, seeds[1:2], k))
        est = odometry_step(est, measured, DT, params)
        exact = odometry_step(exact, speeds, DT, params)
    drift = np.hypot(est[:, 0] - exact[:, 0], est[:, 1] - exact[:, 1])
    assert np.all(drift > 1e-3)
    assert len(set(np.round(drift, 9).tolist())) == 3
    np.testing.assert_array_equal(encoder_noise(speeds, 0.0, seeds, 0), speeds)
