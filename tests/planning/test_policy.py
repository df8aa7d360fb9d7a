"""The policy method: loading, clipping, the observation's frames, its documented options."""

from __future__ import annotations

import numpy as np
import pytest
from planner_checks import check_doc_page

from mecanav.planning.avoidance.command import CommandOptions
from mecanav.planning.avoidance.policy import (
    PolicyOptions,
    clip_action,
    load_policy,
    observation,
    probe_policy,
    pursue_carrot,
)


def test_options_are_documented() -> None:
    check_doc_page("policy.md", PolicyOptions, shared=(CommandOptions,))


def test_an_entry_point_loads_and_bad_paths_are_value_errors(tmp_path) -> None:
    assert load_policy("mecanav.planning.avoidance.policy:pursue_carrot") is pursue_carrot
    for path, message in [
        ("no_such_module_x:act", "cannot load"),
        ("mecanav.planning.avoidance.policy", "module:callable"),
        ("mecanav.planning.avoidance.policy:POSITION_LIMIT_M", "not callable"),
        (str(tmp_path / "missing.onnx"), "no such file"),
    ]:
        with pytest.raises(ValueError, match=message):
            load_policy(path)
    with pytest.raises(ValueError, match="cannot load"):
        PolicyOptions(path="no_such_module_x:act")


def _wrong_shape(obs: dict) -> np.ndarray:
    return np.zeros((len(obs["twist"]), 2))


def _not_finite(obs: dict) -> np.ndarray:
    return np.full((len(obs["twist"]), 3), np.inf)


def _raises(obs: dict) -> np.ndarray:
    raise KeyError("lidar")


def test_a_policy_that_cannot_answer_an_observation_is_a_value_error() -> None:
    for fn, message in [
        (_wrong_shape, "one .vx, vy, omega. row per world"),
        (_not_finite, "non-finite command"),
        (_raises, "failed on a one-world observation .KeyError"),
        (print, "failed|must return"),
    ]:
        with pytest.raises(ValueError, match=message):
            probe_policy(fn, "test:fn")
    probe_policy(pursue_carrot, "mecanav.planning.avoidance.policy:pursue_carrot")


def test_commands_are_clipped_to_the_limits() -> None:
    options = PolicyOptions(max_speed_m_s=0.4, max_yaw_rate_rad_s=0.5)
    out = clip_action(np.array([[1.0, -1.0, 2.0], [0.1, np.nan, -0.2]]), options)
    assert np.array_equal(out, [[0.4, -0.4, 0.5], [0.1, 0.0, -0.2]])


def test_observation_is_in_the_body_frame() -> None:
    pose = np.array([[1.0, 1.0, np.pi / 2]])  # facing +y
    velocity = np.array([[0.0, 0.3, 0.1]])  # moving forward
    obs = observation(
        np.array([[np.nan, 1.5]]), 4.0, pose, velocity, np.array([1.0, 3.0]),
        np.array([[2.0, 1.0]]),
    )  # fmt: skip
    assert np.array_equal(obs["sonar_m"], [[4.0, 1.5]])
    assert np.array_equal(obs["sonar_valid"], [[0, 1]])
    np.testing.assert_allclose(obs["goal_m"], [[2.0, 0.0]], atol=1e-6)  # 2 m ahead
    np.testing.assert_allclose(obs["carrot_m"], [[0.0, -1.0]], atol=1e-6)  # 1 m to the right
    np.testing.assert_allclose(obs["twist"], [[0.3, 0.0, 0.1]], atol=1e-6)
    action = pursue_carrot({"carrot_m": obs["carrot_m"]})
    np.testing.assert_allclose(action, [[0.0, -0.3, 0.0]], atol=1e-6)
