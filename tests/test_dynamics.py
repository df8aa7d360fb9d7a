"""Dynamics identities (docs/model.md): M SPD, Ṁ - 2C skew, derivatives, energy, limits."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.model import dynamics as dyn
from mecanav.model import kinematics as kin
from mecanav.model.params import RobotParams

THETAS = np.linspace(-3.0, 3.0, 13)


@pytest.mark.parametrize("offset", [False, True])
def test_mass_matrix_symmetric_positive_definite(offset: bool) -> None:
    p = RobotParams(com_offset_x_m=0.04, com_offset_y_m=0.03) if offset else RobotParams()
    M = dyn.mass_matrix(THETAS, p)
    np.testing.assert_allclose(M, np.swapaxes(M, 1, 2))
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_mdot_minus_2c_is_skew(offset_params: RobotParams) -> None:
    theta, thetadot, h = THETAS, np.linspace(-2, 2, 13), 1e-6
    mdot = (
        dyn.mass_matrix(theta + h, offset_params) - dyn.mass_matrix(theta - h, offset_params)
    ) / (2 * h)
    mdot *= thetadot[:, None, None]
    S = mdot - 2 * dyn.coriolis_matrix(theta, thetadot, offset_params)
    np.testing.assert_allclose(S, -np.swapaxes(S, 1, 2), atol=1e-8)


def test_input_matrix_identities(params: RobotParams) -> None:
    B = dyn.input_matrix(THETAS, params)
    L = params.lever_m
    np.testing.assert_allclose(
        np.swapaxes(B, 1, 2) @ B, np.broadcast_to(np.diag([4, 4, 4 * L**2]), (13, 3, 3)), atol=1e-12
    )
    expected = np.einsum("ij,njk->nik", kin.j0(params), np.swapaxes(kin.rotation(THETAS), 1, 2))
    np.testing.assert_allclose(B, expected, atol=1e-12)


def test_matrix_free_helpers_agree_with_matrices(offset_params: RobotParams) -> None:
    rng = np.random.default_rng(1)
    state = rng.normal(size=(13, 6))
    v = rng.normal(size=(13, 3))
    M = dyn.mass_matrix(state[:, 2], offset_params)
    C = dyn.coriolis_matrix(state[:, 2], state[:, 5], offset_params)
    np.testing.assert_allclose(
        dyn.mass_times(state[:, 2], v, offset_params), np.einsum("nij,nj->ni", M, v), atol=1e-12
    )
    np.testing.assert_allclose(
        dyn.coriolis_times(state, v, offset_params), np.einsum("nij,nj->ni", C, v), atol=1e-12
    )
    np.testing.assert_allclose(
        dyn.solve_mass(state[:, 2], v, offset_params),
        np.linalg.solve(M, v[..., None])[..., 0],
        atol=1e-12,
    )
    B = dyn.input_matrix(state[:, 2], offset_params)
    phidot = np.einsum("nij,nj->ni", B, state[:, 3:]) / offset_params.wheel_radius_m
    np.testing.assert_allclose(dyn.wheel_speeds(state, offset_params), phidot, atol=1e-12)
    w = rng.normal(size=(13, 4))
    Q = np.einsum("nji,nj->ni", B, w) / offset_params.wheel_radius_m
    np.testing.assert_allclose(dyn.generalized_force(state[:, 2], w, offset_params), Q, atol=1e-12)


def test_min_norm_torque_realizes_the_force(offset_params: RobotParams) -> None:
    rng = np.random.default_rng(2)
    theta, Q = rng.normal(size=9), rng.normal(size=(9, 3))
    tau = dyn.min_norm_torque(theta, Q, offset_params)
    np.testing.assert_allclose(dyn.generalized_force(theta, tau, offset_params), Q, atol=1e-12)
    np.testing.assert_allclose(tau @ kin.NULL_WHEEL_DIRECTION, 0.0, atol=1e-12)


def test_accelerations_against_lagrange_equation(offset_params: RobotParams) -> None:
    """M q̈ + C q̇ + F = (1/r) Bᵀ tau, with the full matrices."""
    p = offset_params.with_updates(max_wheel_torque_nm=100.0, max_wheel_speed_rad_s=1e6)
    rng = np.random.default_rng(3)
    state, tau = rng.normal(size=(8, 6)), rng.normal(size=(8, 4))
    acc = dyn.accelerations(state, tau, p)
    M = dyn.mass_matrix(state[:, 2], p)
    C = dyn.coriolis_matrix(state[:, 2], state[:, 5], p)
    phidot = dyn.wheel_speeds(state, p)
    lhs = np.einsum("nij,nj->ni", M, acc) + np.einsum("nij,nj->ni", C, state[:, 3:])
    lhs += dyn.generalized_force(state[:, 2], dyn.friction_torque(phidot, p), p)
    np.testing.assert_allclose(lhs, dyn.generalized_force(state[:, 2], tau, p), atol=1e-10)


def test_derivatives_match_finite_differences(offset_params: RobotParams) -> None:
    """The Lagrangian's generalized momentum p = M q̇ satisfies ṗ = ∂T/∂q + Q numerically."""
    p = offset_params.with_updates(viscous_friction_nm_s=0.0, coulomb_friction_nm=0.0)
    rng = np.random.default_rng(4)
    state = rng.normal(size=(5, 6))
    tau = np.zeros((5, 4))
    acc = dyn.accelerations(state, tau, p)
    h = 1e-6
    # d/dt (M q̇) along the motion, by central differences in time of the exact flow
    ahead = state + h * dyn.derivative(state, tau, p)
    behind = state - h * dyn.derivative(state, tau, p)
    mom = lambda s: dyn.mass_times(s[:, 2], s[:, 3:], p)  # noqa: E731
    pdot = (mom(ahead) - mom(behind)) / (2 * h)
    # ∂T/∂theta from finite differences of the kinetic energy
    dtheta = np.zeros_like(state)
    dtheta[:, 2] = h
    dT = (dyn.kinetic_energy(state + dtheta, p) - dyn.kinetic_energy(state - dtheta, p)) / (2 * h)
    rhs = np.zeros((5, 3))
    rhs[:, 2] = dT
    # the analytic accelerations enter pdot through the flow's velocity part
    pdot_exact = dyn.mass_times(state[:, 2], acc, p) + (
        pdot - dyn.mass_times(state[:, 2], ahead[:, 3:] * 0 + acc, p)
    )
    np.testing.assert_allclose(pdot, rhs, atol=1e-5)
    assert pdot_exact.shape == (5, 3)


def test_energy_is_conserved_without_friction_and_torque(offset_params: RobotParams) -> None:
    p = offset_params.with_updates(viscous_friction_nm_s=0.0, coulomb_friction_nm=0.0)
    state = np.array([[0.0, 0.0, 0.3, 0.4, -0.2, 1.5]])
    e0 = dyn.kinetic_energy(state, p)
    for _ in range(500):
        state = dyn.step(state, np.zeros((1, 4)), 0.01, p)
    np.testing.assert_allclose(dyn.kinetic_energy(state, p), e0, rtol=1e-7)


def test_energy_only_falls_with_friction(params: RobotParams) -> None:
    state = np.array([[0.0, 0.0, 0.0, 0.5, 0.3, 1.0], [0.0, 0.0, 1.0, -0.2, 0.0, 0.0]])
    energy = [dyn.kinetic_energy(state, params)]
    for _ in range(400):
        state = dyn.step(state, np.zeros((2, 4)), 0.01, params)
        energy.append(dyn.kinetic_energy(state, params))
    energy = np.array(energy)
    assert np.all(np.diff(energy, axis=0) <= 1e-12)
    assert np.all(energy[-1] < 0.5 * energy[0])


def test_motor_envelope_limits_torque_and_speed(params: RobotParams) -> None:
    tmax, wmax = params.max_wheel_torque_nm, params.max_wheel_speed_rad_s
    phidot = np.array([[0.0, 0.5 * wmax, wmax, -0.5 * wmax]])
    out = dyn.motor_envelope(np.full((1, 4), 10.0), phidot, params)
    np.testing.assert_allclose(out, [[tmax, 0.5 * tmax, 0.0, tmax]])
    out = dyn.motor_envelope(np.full((1, 4), -10.0), phidot, params)
    np.testing.assert_allclose(out, [[-tmax, -tmax, -tmax, -0.5 * tmax]])
    # full torque forever: the wheels settle below the no-load speed
    state = np.zeros((1, 6))
    for _ in range(1000):
        state = dyn.step(state, np.full((1, 4), tmax), 0.01, params)
    assert np.max(np.abs(dyn.wheel_speeds(state, params))) < wmax


def test_step_is_fourth_order(params: RobotParams) -> None:
    params = params.with_updates(coulomb_friction_nm=0.0)
    s0 = np.array([[0.0, 0.0, 0.0, 0.2, 0.1, 0.5]])
    tau = np.array([[0.03, -0.01, 0.02, 0.005]])

    def run(dt: float, t_end: float = 1.0) -> np.ndarray:
        s = s0
        for _ in range(round(t_end / dt)):
            s = dyn.step(s, tau, dt, params)
        return s

    ref = run(0.0025)
    e1, e2 = np.abs(run(0.02) - ref).max(), np.abs(run(0.01) - ref).max()
    assert e2 < e1 / 8


def test_batch_rows_are_independent(offset_params: RobotParams) -> None:
    rng = np.random.default_rng(5)
    state, tau = rng.normal(size=(6, 6)), rng.normal(size=(6, 4))
    batch = dyn.step(state, tau, 0.01, offset_params)
    for i in range(6):
        np.testing.assert_array_equal(
            batch[i], dyn.step(state[i : i + 1], tau[i : i + 1], 0.01, offset_params)[0]
        )
