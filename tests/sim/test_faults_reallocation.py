"""Torque reallocation: the rank of every wheel subset, and the force kept with a wheel dead."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mecanav.control.reallocation import (
    allocation_rank,
    lost_direction,
    reallocate,
    wheel_rows,
)
from mecanav.model.params import RobotParams


def test_any_three_wheels_span_the_plane_two_do_not(params: RobotParams) -> None:
    assert allocation_rank(params, np.ones(4, dtype=bool)) == 3
    rows = wheel_rows(params)
    for dead in range(4):
        healthy = np.arange(4) != dead
        assert allocation_rank(params, healthy) == 3
        assert lost_direction(params, healthy) is None
        assert abs(np.linalg.det(rows[healthy])) == pytest.approx(4 * params.lever_m)
    for pair in itertools.combinations(range(4), 2):
        healthy = np.isin(np.arange(4), pair)
        assert allocation_rank(params, healthy) == 2
        lost = lost_direction(params, healthy)
        assert lost is not None and np.allclose(rows[healthy] @ lost, 0.0, atol=1e-12)
        assert np.linalg.norm(lost) == pytest.approx(1.0)
    assert allocation_rank(params, np.zeros(4, dtype=bool)) == 0


def test_reallocation_keeps_the_force_with_a_wheel_dead(params: RobotParams) -> None:
    rng = np.random.default_rng(3)
    tau = rng.uniform(-0.3, 0.3, size=(16, 4))
    tau -= np.outer(tau @ [1, 1, -1, -1], [1, 1, -1, -1]) / 4  # the controller's min-norm form
    eta = np.ones((16, 4))
    eta[np.arange(16), np.arange(16) % 4] = 0.0
    out = reallocate(tau, eta, params)
    rows = wheel_rows(params)
    np.testing.assert_allclose((eta * out) @ rows, tau @ rows, atol=1e-12)
    assert np.all(out[eta == 0.0] == 0.0)
    healthy = reallocate(tau, np.ones((16, 4)), params)
    np.testing.assert_allclose(healthy, tau, atol=1e-12)
    # one row reallocated alone equals that row of the batch, bit for bit
    np.testing.assert_array_equal(reallocate(tau[5:6], eta[5:6], params)[0], out[5])


def test_reallocation_stays_within_the_stall_torque(params: RobotParams) -> None:
    tau = np.array([[1.9, 1.9, 1.9, 1.9]])
    eta = np.array([[1.0, 0.0, 1.0, 1.0]])
    out = reallocate(tau, eta, params)
    assert np.max(np.abs(out)) == pytest.approx(params.max_wheel_torque_nm)
    two_dead = reallocate(tau, np.array([[0.0, 0.0, 1.0, 1.0]]), params)
    assert np.all(np.isfinite(two_dead)) and np.all(two_dead[0, :2] == 0.0)
