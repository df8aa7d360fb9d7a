"""The native vector env: spaces, next-step autoreset, seeding, and world i == the single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector.utils import batch_space

import mecanav.gym  # noqa: F401  (registers the id)
from mecanav.gym import ENV_ID
from mecanav.gym.vector import NavigateVectorEnv

SHORT = {"length_m": 2.0, "time_limit_factor": 1.0}
"""Episodes of at most about 8 s (40 steps of 10 ticks)."""
OPTIONS = {"family": "crossing", "family_options": SHORT, "action_repeat": 10, "obstacle_slots": 2}
VARIANTS = {
    "truth": OPTIONS,
    "faults": OPTIONS | {"family": "faults"},
    **{
        f"faults+{name}": OPTIONS | {"family": "faults", "tracker": name}
        for name in ("oracle", "kalman", "two_point")
    },
}
"""The truth's table on crossing episodes; faulty episodes with the truth's or a tracker's."""


def _vec(n: int, options: dict = OPTIONS) -> NavigateVectorEnv:
    env = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **options)
    assert isinstance(env, NavigateVectorEnv)
    return env


def _equal(a: dict, b: dict, i: int) -> bool:
    return all(np.array_equal(a[k], b[k][i]) for k in a)


@pytest.mark.parametrize("variant", VARIANTS)
def test_spaces_are_the_batched_single_spaces(variant: str) -> None:
    venv, env = _vec(3, VARIANTS[variant]), gym.make(ENV_ID, **VARIANTS[variant])
    assert venv.single_observation_space == env.observation_space
    assert venv.single_action_space == env.action_space
    assert venv.observation_space == batch_space(env.observation_space, 3)
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)


@pytest.mark.parametrize("variant", VARIANTS)
def test_world_i_is_the_single_env_with_seed_s_plus_i_across_autoresets(variant: str) -> None:
    venv, env = _vec(3, VARIANTS[variant]), gym.make(ENV_ID, **VARIANTS[variant])
    wanted = 5 if "faults" in variant else 2  # episodes 0-5 of `faults`: every fault kind
    obs, _ = venv.reset(seed=10)
    single, _ = env.reset(seed=12)
    assert _equal(single, obs, 2)
    rng = np.random.default_rng(0)
    resets = masked = 0
    ended = False
    for _ in range(500):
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
        masked += int(obs["obstacles_mask"][2].sum())
        ended = bool(terminated[2] or truncated[2]) and not ended
        if resets == wanted:
            break
    assert resets == wanted
    assert masked > 0  # the table held something


@pytest.mark.parametrize("variant", ["truth", "faults+kalman"])
def test_same_seed_same_rollout(variant: str) -> None:
    runs = []
    for _ in range(2):
        venv = _vec(4, VARIANTS[variant])
        obs, _ = venv.reset(seed=3)
        trace = [obs["sonar_m"].copy()]
        for k in range(25):
            obs, reward, *_ = venv.step(
                np.tile([0.4, 0.1 * (k % 3), 0.0], (4, 1)).astype(np.float32)
            )
            trace.append(reward.copy())
            trace.append(obs.get("obstacles", reward).copy())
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
