"""The single env: Gymnasium's checker on every family, episodes, rewards and metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mecanav.gym  # noqa: F401  (registers the id)
from mecanav.gym import ENV_ID
from mecanav.perception import available_trackers
from mecanav.scenario.families import available_families


@pytest.mark.parametrize("family", available_families())
def test_check_env_every_family(family: str) -> None:
    env = gym.make(ENV_ID, family=family, obstacle_slots=3, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("tracker", available_trackers())
def test_check_env_with_every_trackers_table(tracker: str) -> None:
    env = gym.make(ENV_ID, family="faults", obstacle_slots=3, tracker=tracker)
    check_env(env.unwrapped, skip_render_check=True)


def test_an_unknown_tracker_is_refused() -> None:
    with pytest.raises(ValueError, match="tracker: must be None or one of"):
        gym.make(ENV_ID, tracker="kalmann")


def test_a_dead_sensor_shows_as_invalid_and_a_stuck_one_reads_its_value() -> None:
    """Episodes 0 and 1 of `faults` kill and stick one sensor from the start."""
    env = gym.make(ENV_ID, family="faults")
    for index, kind in ((0, "sensor_dead"), (1, "sensor_stuck")):
        obs, _ = env.reset(seed=0, options={"index": index})
        fault = env.unwrapped.worlds.scenarios[0].faults[0]
        assert fault.kind == kind
        s = fault.sensor - 1
        valid, sonar = [], []
        for _ in range(2000):
            obs, _, terminated, truncated, _ = env.step(_carrot_policy(obs))
            valid.append(obs["sonar_valid"].copy())
            sonar.append(obs["sonar_m"].copy())
            if terminated or truncated:
                break
        valid, sonar = np.array(valid), np.array(sonar)
        if kind == "sensor_dead":
            assert not valid[:, s].any()
        else:
            assert valid[:, s].all() and np.allclose(sonar[:, s], fault.value)
        others = np.delete(valid, s, axis=1)
        assert others.any()


def test_tracker_table_holds_the_tracks_in_the_body_frame() -> None:
    """The kalman table's rows are its tracks seen from the robot, nearest first."""
    env = gym.make(ENV_ID, family="crossing", obstacle_slots=2, tracker="kalman")
    env.reset(seed=4)
    worlds = env.unwrapped.worlds
    found = False
    for _ in range(300):
        obs, _, terminated, truncated, _ = env.step(np.array([0.3, 0.0, 0.0], dtype=np.float32))
        tracks = worlds.stepper.tracks
        valid = tracks.valid[0]
        assert obs["obstacles_mask"].sum() == min(2, valid.sum())
        if valid.any():
            found = True
            pose = worlds.stepper.state[0, :3]
            rel = tracks.position_m[0, valid] - pose[:2]
            c, s = np.cos(pose[2]), np.sin(pose[2])
            body = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], 1)
            nearest = body[np.argmin(np.hypot(body[:, 0], body[:, 1]))]
            assert np.allclose(obs["obstacles"][0, :2], nearest, atol=1e-5)
            assert obs["obstacles"][0, 4] == np.float32(0.15)
        if terminated or truncated:
            break
    assert found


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
    with pytest.raises(ValueError, match="trackr: unknown key; did you mean 'tracker'"):
        gym.make(ENV_ID, family="oblique", trackr="kalman")
    with pytest.raises(ValueError, match="trackr: unknown key; did you mean 'tracker'"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", trackr="x")
    with pytest.raises(ValueError, match="family: unknown family 'obliqe'; did you mean 'oblique'"):
        gym.make(ENV_ID, family="obliqe")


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
