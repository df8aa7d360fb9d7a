"""The single env: Gymnasium's checker on every family, episodes, rewards and metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mecanav.gym  # noqa: F401  (registers the id)
from mecanav.gym import ENV_ID
from mecanav.scenario.families import available_families

FAULTY = ("faults",)
"""Families whose episodes carry faults, which the environments refuse."""


@pytest.mark.parametrize("family", [f for f in available_families() if f not in FAULTY])
def test_check_env_every_family(family: str) -> None:
    env = gym.make(ENV_ID, family=family, obstacle_slots=3, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("family", FAULTY)
def test_a_family_with_faults_is_refused_with_one_clear_error(family: str) -> None:
    with pytest.raises(ValueError, match="do not simulate faults"):
        gym.make(ENV_ID, family=family).reset(seed=0)


def _carrot_policy(obs: dict[str, np.ndarray]) -> np.ndarray:
    c = obs["carrot_m"]
    return np.clip(np.array([c[0], c[1], 0.0]), -0.5, 0.5).astype(np.float32)


def test_pursuing_the_carrot_reaches_the_goal_and_reports_metrics() -> None:
    env = gym.make(ENV_ID, family="oblique", action_repeat=5, terminate_on_contact=False)
    obs, info = env.reset(seed=0)
    assert info["index"] == 0
    total, progress = 0.0, 0.0
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(_carrot_policy(obs))
        total += reward
        progress += info["progress_m"]
        if terminated or truncated:
            break
    metrics = info["metrics"]
    assert terminated and not truncated
    assert metrics["timeout"] is False and metrics["time_to_goal_s"] > 0
    # the path is 8 m long; the robot travels about that far and progresses along all of it
    assert metrics["path_length_m"] == pytest.approx(8.0, abs=0.5)
    assert progress == pytest.approx(8.0, abs=0.2)
    assert total > 0


def test_standing_still_truncates_at_the_time_limit() -> None:
    options = {"length_m": 2.0, "time_limit_factor": 1.0}
    env = gym.make(ENV_ID, family="crossing", family_options=options, action_repeat=20)
    env.reset(seed=1)
    for _ in range(1000):
        _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        assert reward <= 0
        if terminated or truncated:
            break
    assert truncated or info["metrics"]["collided"]
    assert info["metrics"]["path_length_m"] < 0.5


def test_reset_without_seed_takes_the_next_episode() -> None:
    env = gym.make(ENV_ID, family="oblique")
    _, first = env.reset(seed=4)
    _, second = env.reset()
    _, again = env.reset(seed=4, options={"index": 1})
    assert (first["seed"], first["index"]) == (4, 0)
    assert (second["seed"], second["index"]) == (4, 1)
    assert second["scenario"] == again["scenario"]


def test_torque_actions_move_the_robot() -> None:
    env = gym.make(ENV_ID, family="oblique", action_type="torque")
    assert env.action_space.shape == (4,)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.full(4, 0.5, dtype=np.float32))
    assert np.abs(obs["twist"][:2]).max() > 0.01


def test_unknown_option_suggests_the_nearest() -> None:
    with pytest.raises(ValueError, match="did you mean 'collision'"):
        gym.make(ENV_ID, family="oblique", reward={"colision": 1.0})


def test_info_metrics_are_the_benchmark_metrics_of_the_episode() -> None:
    """The metrics accumulated tick by tick equal mecanav.metrics.episode on the recorded
    episode (to rounding: sums are taken in another order)."""
    from mecanav.metrics.episode import episode_metrics
    from mecanav.sim.recording import Recording

    env = gym.make(ENV_ID, family="crossing", family_options={"length_m": 2.0},
                   terminate_on_contact=False)  # fmt: skip
    obs, _ = env.reset(seed=5)
    worlds = env.unwrapped.worlds
    states, centres = [worlds.stepper.state[0].copy()], [worlds.sensed.centres_m[0].copy()]
    rng = np.random.default_rng(1)
    while True:
        action = _carrot_policy(obs) + rng.normal(0, 0.1, 3).astype(np.float32)
        obs, _, terminated, truncated, info = env.step(action)
        states.append(worlds.stepper.state[0].copy())
        centres.append(worlds.sensed.centres_m[0].copy())
        if terminated or truncated:
            break
    field = worlds.stepper.field
    rec = Recording(
        t=np.arange(len(states)) * worlds.template.simulation.control_period_s,
        channels={"state": np.array(states)[:, None], "obstacles": np.array(centres)[:, None]},
        reached_goal=np.array([terminated]),
        arrival_index=np.array([len(states) - 1]),
        meta={
            "control_period_s": worlds.template.simulation.control_period_s,
            "robot_radius_m": worlds.params.radius_m,
            "obstacle_radius_m": field.radius_m,
            "obstacle_active": field.active,
        },
    )
    expect = episode_metrics(rec, None)
    got = info["metrics"]
    for name, value in expect.items():
        if name == "encounters":
            continue
        if isinstance(value, float):
            assert got[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
        else:
            assert got[name] == value, name
