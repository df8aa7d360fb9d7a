"""Kinematics identities (Eqs. 1-4)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mecanav.model import kinematics as kin
from mecanav.model.params import RobotParams

finite = st.floats(-5, 5, allow_nan=False)


def test_pseudo_inverse_is_left_inverse(params: RobotParams) -> None:
    np.testing.assert_allclose(kin.j0_pinv(params) @ kin.j0(params), np.eye(3), atol=1e-15)


def test_null_direction_produces_no_motion(params: RobotParams) -> None:
    twist = kin.forward_kinematics(kin.NULL_WHEEL_DIRECTION[None, :], params)
    np.testing.assert_allclose(twist, 0.0, atol=1e-15)
    np.testing.assert_allclose(kin.NULL_WHEEL_DIRECTION @ kin.j0(params), 0.0, atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(arrays(float, (7, 3), elements=finite), arrays(float, (7,), elements=st.floats(-7, 7)))
def test_twist_wheels_twist_round_trip(twist: np.ndarray, theta: np.ndarray) -> None:
    p = RobotParams()
    wheels = kin.inverse_kinematics(twist, p)
    np.testing.assert_allclose(kin.forward_kinematics(wheels, p), twist, atol=1e-12)
    qdot = kin.body_to_world(twist, theta)
    np.testing.assert_allclose(kin.forward_kinematics_world(wheels, theta, p), qdot, atol=1e-12)
    np.testing.assert_allclose(kin.wheel_speeds_from_world(qdot, theta, p), wheels, atol=1e-10)


@settings(max_examples=100, deadline=None)
@given(arrays(float, (5, 3), elements=finite))
def test_consistent_wheel_speeds_satisfy_the_constraint(twist: np.ndarray) -> None:
    wheels = kin.inverse_kinematics(twist, RobotParams())
    np.testing.assert_allclose(kin.consistency_residual(wheels), 0.0, atol=1e-10)


def test_rotation_matches_body_to_world() -> None:
    theta = np.array([0.0, 0.7, -2.5])
    twist = np.array([[1.0, 0.0, 0.1], [0.3, -0.4, 0.0], [0.0, 1.0, -1.0]])
    via_matrix = np.einsum("nij,nj->ni", kin.rotation(theta), twist)
    np.testing.assert_allclose(kin.body_to_world(twist, theta), via_matrix, atol=1e-15)
    np.testing.assert_allclose(kin.world_to_body(via_matrix, theta), twist, atol=1e-15)


def test_forward_motion_turns_all_wheels_equally(params: RobotParams) -> None:
    wheels = kin.inverse_kinematics(np.array([[0.5, 0.0, 0.0]]), params)
    np.testing.assert_allclose(wheels, 0.5 / params.wheel_radius_m)


def test_wrap_angle_range() -> None:
    a = np.linspace(-20, 20, 1001)
    w = kin.wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert kin.wrap_angle(np.array(-np.pi)) == np.pi


def test_a_row_of_the_kinematics_never_depends_on_the_other_rows() -> None:
    """Forward and inverse kinematics (and the odometry built on them) give a row the same
    bits in a batch of any size as alone (a BLAS product adds in an order of its own choosing
    for each row count)."""
    from mecanav.model.kinematics import forward_kinematics, inverse_kinematics
    from mecanav.perception.odometry import odometry_step

    params = RobotParams()
    rng = np.random.default_rng(11)
    for n in (2, 3, 17, 300):
        wheels, twist = rng.normal(size=(n, 4)) * 5, rng.normal(size=(n, 3))
        pose = rng.normal(size=(n, 3))
        fk, ik = forward_kinematics(wheels, params), inverse_kinematics(twist, params)
        odo = odometry_step(pose, wheels, 0.02, params)
        for i in (0, n // 2, n - 1):
            assert fk[i].tobytes() == forward_kinematics(wheels[i : i + 1], params)[0].tobytes()
            assert ik[i].tobytes() == inverse_kinematics(twist[i : i + 1], params)[0].tobytes()
            one = odometry_step(pose[i : i + 1], wheels[i : i + 1], 0.02, params)
            assert odo[i].tobytes() == one[0].tobytes()
