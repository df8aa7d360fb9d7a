"""The native vector env: spaces, next-step autoreset, seeding, and world i == the single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

import mecanav.gym  # noqa: F401  (registers the id)
from mecanav.gym import ENV_ID
from mecanav.gym.vector import NavigateVectorEnv

SHORT = {"length_m": 2.0, "time_limit_factor": 1.0}
"""Episodes of at most about 8 s (40 steps of 10 ticks)."""
OPTIONS = {"family": "crossing", "family_options": SHORT, "action_repeat": 10, "obstacle_slots": 2}


def _vec(n: int) -> NavigateVectorEnv:
    env = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **OPTIONS)
    assert isinstance(env, NavigateVectorEnv)
    return env


def _equal(a: dict, b: dict, i: int) -> bool:
    return all(np.array_equal(a[k], b[k][i]) for k in a)


def test_spaces_are_the_batched_single_spaces() -> None:
    venv, env = _vec(3), gym.make(ENV_ID, **OPTIONS)
    assert venv.single_observation_space == env.observation_space
    assert venv.single_action_space == env.action_space
    assert venv.observation_space == batch_space(env.observation_space, 3)
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)


def test_world_i_is_the_single_env_with_seed_s_plus_i_across_autoresets() -> None:
    venv, env = _vec(3), gym.make(ENV_ID, **OPTIONS)
    obs, _ = venv.reset(seed=10)
    single, _ = env.reset(seed=12)
    assert _equal(single, obs, 2)
    rng = np.random.default_rng(0)
    resets = 0
    ended = False
    for _ in range(200):
        actions = rng.uniform(-0.3, 0.5, (3, 3)).astype(np.float32)
        obs, reward, terminated, truncated, _ = venv.step(actions)
        if ended:  # next-step autoreset: world 2 restarts, reward 0, not done
            single, _ = env.reset()
            assert reward[2] == 0 and not terminated[2] and not truncated[2]
            resets += 1
        else:
            single, r, te, tr, _ = env.step(actions[2])
            assert (r, te, tr) == (reward[2], terminated[2], truncated[2])
        assert _equal(single, obs, 2)
        ended = bool(terminated[2] or truncated[2]) and not ended
        if resets == 2:
            break
    assert resets == 2


def test_same_seed_same_rollout() -> None:
    runs = []
    for _ in range(2):
        venv = _vec(4)
        obs, _ = venv.reset(seed=3)
        trace = [obs["sonar_m"].copy()]
        for k in range(25):
            obs, reward, *_ = venv.step(
                np.tile([0.4, 0.1 * (k % 3), 0.0], (4, 1)).astype(np.float32)
            )
            trace.append(reward.copy())
        runs.append(np.concatenate([np.ravel(t) for t in trace]))
    assert np.array_equal(runs[0], runs[1])


def test_episode_metrics_arrive_in_info_when_an_episode_ends() -> None:
    venv = _vec(2)
    venv.reset(seed=0)
    for _ in range(100):
        _, _, terminated, truncated, info = venv.step(np.zeros((2, 3), dtype=np.float32))
        if (terminated | truncated).any():
            break
    done = terminated | truncated
    assert np.array_equal(info["_metrics"], done)
    i = int(np.flatnonzero(done)[0])
    assert info["metrics"]["path_length_m"][i] < 0.5
