"""``dwa``: the dynamic window from the dynamics, rollouts, the choice, contract, scenarios."""

from __future__ import annotations

import numpy as np
import pytest
from planner_checks import (
    check_crossing_passed,
    check_doc_page,
    check_obstacle_free_run,
    check_planner,
    context,
    planner_input,
    scenario,
    tracks_table,
)

from mecanav.model import dynamics
from mecanav.model.params import RobotParams
from mecanav.planning.avoidance import make_planner
from mecanav.planning.avoidance.command import CommandOptions
from mecanav.planning.avoidance.dwa import (
    DwaOptions,
    rollout_offsets,
    window_offsets,
    window_size,
)
from mecanav.planning.avoidance.neighbours import ObstacleOptions
from mecanav.scenario.validate import ConfigError
from mecanav.types import AVOIDING


def test_planner_contract() -> None:
    check_planner("dwa")
    check_planner("dwa", {"echo_points": True, "grid_xy": 5, "grid_yaw": 1})


def test_window_vertices_use_the_allowed_share_of_the_stall_torque() -> None:
    """Each vertex of the window, and a point on its face, needs exactly ``accel_fraction``
    of the stall torque at the most loaded wheel (minimum-norm torques, no friction)."""
    params, fraction, dt = RobotParams(), 0.5, 0.02
    dv, dw = window_size(params, fraction, dt)
    accel = np.array([
        [dv / dt, 0.0, 0.0], [0.0, dv / dt, 0.0], [0.0, 0.0, dw / dt],
        [dv / dt / 3, -dv / dt / 3, dw / dt / 3],
    ])  # fmt: skip
    theta = np.zeros(len(accel))
    tau = dynamics.min_norm_torque(theta, dynamics.mass_times(theta, accel, params), params)
    np.testing.assert_allclose(
        np.abs(tau).max(axis=1), fraction * params.max_wheel_torque_nm, rtol=1e-12
    )


def test_window_grid_is_the_octahedron() -> None:
    g = window_offsets(DwaOptions(grid_xy=9, grid_yaw=5))
    assert (np.abs(g).sum(axis=1) <= 1 + 1e-12).all()
    assert len(g) == 41 + 2 * 13 + 2 * 1  # |i| + |j| <= 4, 2 and 0 on the 9 x 9 grid
    assert any((row == 0).all() for row in g)  # the present twist is kept


def test_rollouts_are_arcs_of_the_body_twist() -> None:
    times = np.array([1.0, 2.0])
    straight = rollout_offsets(np.array([np.pi / 2]), np.array([[[0.3, 0.1, 0.0]]]), times)
    np.testing.assert_allclose(straight[0, 0], [[-0.1, 0.3], [-0.2, 0.6]], atol=1e-12)
    # a full turn in 2 s at constant body velocity comes back to the start
    circle = rollout_offsets(np.array([0.3]), np.array([[[0.2, 0.0, np.pi]]]), times)
    np.testing.assert_allclose(circle[0, 0, 1], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.hypot(*circle[0, 0, 0]), 2 * 0.2 / np.pi, rtol=1e-12)


def test_sampled_twists_respect_the_wheel_and_speed_limits() -> None:
    ctx = context()
    planner = make_planner("dwa", {}, ctx)
    pose = np.array([[0.0, 0.0, 0.4]])
    twist, ok = planner.samples(pose, np.array([[0.45, 0.2, 0.5]]))
    wheels = np.abs(twist[..., 0]) + np.abs(twist[..., 1]) + 0.3 * np.abs(twist[..., 2])
    assert ok.any() and not ok.all()
    assert (wheels[ok] <= 1.0 + 1e-12).all()
    assert (np.hypot(twist[ok][:, 0], twist[ok][:, 1]) <= 0.5 + 1e-12).all()


def test_obstacle_ahead_is_avoided_within_the_window() -> None:
    ctx = context()
    planner = make_planner("dwa", {}, ctx)
    state = planner.init(1)
    pose, vel = np.array([[1.0, 0.0, 0.0]]), np.array([[0.28, 0.0, 0.0]])
    tracks = tracks_table(np.array([[[1.9, 0.05]]]), np.zeros((1, 1, 2)))
    new, out = planner.plan(state, planner_input(ctx, 4.0, pose, vel, tracks))
    v = new.command[0, :2]
    assert out.mode[0] == AVOIDING
    dv, _ = window_size(ctx.params, 0.5, 0.02)
    assert abs(v[0] - 0.28) + abs(v[1]) <= dv + 1e-12  # within the window (heading 0)
    assert v[1] < 0.0  # away from the obstacle's side


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"accel_fraction": 1.5}, "avoidance.accel_fraction: must be in (0, 1]"),
        ({"grid_xy": 0}, "avoidance.grid_xy: must be an integer >= 1"),
        ({"horizon": 2.0}, "did you mean 'horizon_s'?"),
    ],
)
def test_bad_options_name_the_field(options: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        scenario("dwa", options)
    assert needle in str(err.value)


def test_obstacle_free_run_tracks_what_none_tracks() -> None:
    check_obstacle_free_run("dwa")


def test_crossing_obstacle_is_given_way_without_contact() -> None:
    check_crossing_passed("dwa")


def test_doc_page_lists_every_option_with_its_default() -> None:
    check_doc_page("dwa.md", DwaOptions, (CommandOptions, ObstacleOptions))
