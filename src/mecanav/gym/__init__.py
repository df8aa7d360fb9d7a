"""Gymnasium environments on the batch simulator; importing this package registers them.

``gymnasium.make("mecanav/Navigate-v0", family="oblique")`` gives one world
(:class:`mecanav.gym.env.NavigateEnv`); ``gymnasium.make_vec("mecanav/Navigate-v0",
num_envs=N, vectorization_mode="vector_entry_point")`` gives N worlds stepped together
(:class:`mecanav.gym.vector.NavigateVectorEnv`). Spaces, rewards and options: docs/gym.md.
"""

from __future__ import annotations

import gymnasium

ENV_ID = "mecanav/Navigate-v0"
"""The environment's id."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="mecanav.gym.env:NavigateEnv",
        vector_entry_point="mecanav.gym.vector:NavigateVectorEnv",
    )

__all__ = ["ENV_ID"]
