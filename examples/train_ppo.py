"""Train a PPO policy on mecanav/Navigate-v0 with Stable-Baselines3, then benchmark it.

Needs ``pip install stable-baselines3`` (not a dependency of mecanav). Usage::

    python examples/train_ppo.py --family crossing --steps 200000 --out ppo_crossing.zip
    mecanav bench --suite quick --families crossing --methods priority,policy \\
        --set avoidance.path=examples.train_ppo:policy  # run from the repository root

SB3 trains on its own vectorized env of 16 single envs (``make_vec_env``; the native vector
env is the faster choice for libraries that take a Gymnasium ``VectorEnv``); the trained model
is loaded by :func:`policy`, the entry point ``[avoidance] method = "policy"`` calls with a
batch of observations. On this project's 2-core machine (torch 2.13 CPU, Stable-Baselines3
2.9) PPO trained at 75-140 env steps/s; 4,096 steps took 1 min 39 s and, that short, gave a
policy that neither collided nor reached the goal in its 5 evaluation episodes: learning this
task takes far more steps than a smoke run.
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import numpy as np

import mecanav.gym  # noqa: F401  (registers the id)
from mecanav.gym import ENV_ID

MODEL = os.environ.get("MECANAV_PPO_MODEL", "ppo_crossing.zip")
"""The model :func:`policy` loads (environment variable MECANAV_PPO_MODEL)."""
_LOADED: list = []


def policy(obs: dict[str, np.ndarray]) -> np.ndarray:
    """(N, 3) actions of the trained model for a batch of observations."""
    if not _LOADED:
        from stable_baselines3 import PPO

        _LOADED.append(PPO.load(MODEL, device="cpu"))
    action, _ = _LOADED[0].predict(obs, deterministic=True)
    return np.asarray(action, dtype=float)


def main() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", default="crossing")
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--out", default=MODEL)
    args = parser.parse_args()
    # no obstacle table: the benchmark's policy method observes the sonars, not the truth
    options = {"family": args.family, "action_repeat": 1}
    # SB3 steps its own VecEnv; a DummyVecEnv of single envs works with any SB3 version
    # (the native vector env is the faster choice for libraries that take a Gymnasium VectorEnv).
    envs = make_vec_env(lambda: gym.make(ENV_ID, **options), n_envs=args.envs)
    model = PPO("MultiInputPolicy", envs, n_steps=256, batch_size=1024, verbose=1)
    model.learn(total_timesteps=args.steps)
    model.save(args.out)
    env = gym.make(ENV_ID, **options)
    for seed in range(5):
        obs, _ = env.reset(seed=1000 + seed)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        print(seed, {k: info["metrics"][k] for k in ("success", "collided", "time_to_goal_s")})


if __name__ == "__main__":
    main()
