"""The corrected backstepping controller: convergence, Lyapunov decrease, saturation."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.control.backstepping import (
    BacksteppingGains,
    backstepping_torque,
    lyapunov,
    saturate_uniform,
    tracking_error,
)
from mecanav.control.registry import available_controllers, make_controller
from mecanav.model import dynamics as dyn
from mecanav.model.params import RobotParams
from mecanav.planning.reference import TimedPolyline
from mecanav.types import Reference


def _closed_loop(
    params: RobotParams,
    gains: BacksteppingGains,
    state: np.ndarray,
    ref: TimedPolyline,
    t_end: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Control at every dynamics step; returns times, errors (T, 3) and V (T,)."""
    times, errors, values = [], [], []
    for k in range(round(t_end / dt)):
        r = ref.sample(k * dt)
        tau = backstepping_torque(state, r, gains, params)
        times.append(k * dt)
        errors.append(tracking_error(state, r.pose)[0])
        values.append(lyapunov(state, r, gains, params)[0])
        state = dyn.step(state, tau, dt, params)
    return np.array(times), np.array(errors), np.array(values)


@pytest.fixture
def line() -> TimedPolyline:
    return TimedPolyline(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]), speed_m_s=0.3)


def test_converges_from_initial_error(offset_params: RobotParams, line: TimedPolyline) -> None:
    state = np.zeros((1, 6))
    state[0, :3] = [0.0, 0.3, np.deg2rad(20.0)]
    _, err, _ = _closed_loop(offset_params, BacksteppingGains(), state, line, 12.0, 0.01)
    assert np.hypot(*err[0, :2]) == pytest.approx(0.3)
    assert np.all(np.abs(err[-100:, :2]) < 2e-3)
    assert np.all(np.abs(err[-100:, 2]) < 2e-3)


def test_lyapunov_function_does_not_increase(
    offset_params: RobotParams, line: TimedPolyline
) -> None:
    """Without saturation and with control at every step, V̇ = -eᵀK1e - e2ᵀK2e2 < 0."""
    p = offset_params.with_updates(max_wheel_torque_nm=50.0, max_wheel_speed_rad_s=1e4)
    gains = BacksteppingGains(saturate=False)
    state = np.zeros((1, 6))
    state[0, :3] = [0.0, 0.3, np.deg2rad(20.0)]
    _, _, V = _closed_loop(p, gains, state, line, 6.0, 0.002)
    assert V[-1] < 1e-3 * V[0]
    assert np.all(np.diff(V) <= 1e-9 * V[0])


def test_paper_sign_would_diverge() -> None:
    """Eq. 17 as printed (u1 = q̇_d - e1 with e1 = q_d - q) makes the error grow: ė1 = +e1."""
    e = np.array([0.1])
    for _ in range(100):
        e = e + 0.01 * e  # ė1 = q̇_d - u1 = e1
    assert e[0] > 0.27
    # the corrected law u1 = q̇_d + K1 e1 makes it shrink
    e = np.array([0.1])
    for _ in range(100):
        e = e - 0.01 * 2.0 * e
    assert e[0] < 0.02


def test_saturation_keeps_direction() -> None:
    tau = np.array([[4.0, -2.0, 1.0, 0.0], [0.1, 0.2, -0.3, 0.0]])
    out = saturate_uniform(tau, 2.0)
    np.testing.assert_allclose(out[0], tau[0] / 2)
    np.testing.assert_allclose(out[1], tau[1])


def test_torques_respect_the_limit(params: RobotParams, line: TimedPolyline) -> None:
    state = np.zeros((1, 6))
    state[0, :2] = [2.0, -2.0]  # far from the reference
    tau = backstepping_torque(state, line.sample(0.0), BacksteppingGains(), params)
    assert np.max(np.abs(tau)) == pytest.approx(params.max_wheel_torque_nm)


def test_heading_error_is_wrapped(params: RobotParams) -> None:
    state = np.zeros((1, 6))
    state[0, 2] = np.pi - 0.05
    ref = Reference(np.array([[0.0, 0.0, -np.pi + 0.05]]), np.zeros((1, 3)), np.zeros((1, 3)))
    assert tracking_error(state, ref.pose)[0, 2] == pytest.approx(-0.1)


def test_registry(params: RobotParams) -> None:
    assert "backstepping" in available_controllers()
    ctl = make_controller("backstepping", {"k1_xy_1_s": 3.0}, params)
    assert ctl.gains.k1_xy_1_s == 3.0
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid", {}, params)
    with pytest.raises(ValueError, match="k2_xy_n_s_m"):
        BacksteppingGains(k2_xy_n_s_m=0.0)
