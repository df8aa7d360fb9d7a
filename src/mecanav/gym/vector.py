"""The native vector env: N worlds of ``mecanav/Navigate-v0`` stepped in one simulator call.

``gymnasium.make_vec("mecanav/Navigate-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds :class:`NavigateVectorEnv`. Autoreset is Gymnasium's next-step mode: the step after a
world's episode ends resets that world (its action is ignored, its reward is 0 and it is
neither terminated nor truncated) and returns the new episode's first observation. World i
with ``reset(seed=s)`` runs the episodes of seed ``s + i``, exactly (bit for bit) those of a
single env reset with seed ``s + i``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mecanav.gym import spaces
from mecanav.gym.env import SEED_LIMIT
from mecanav.gym.options import check_options, make_worlds


class NavigateVectorEnv(VectorEnv):
    """N worlds of :class:`mecanav.gym.core.Worlds` behind the VectorEnv API.

    Args:
        num_envs: N.
        render_mode: Not supported by the vector env (None only).
        **options: The keyword options of the single env (docs/gym.md).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(self, num_envs: int, render_mode: str | None = None, **options: Any) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs: must be an integer >= 1 (got {num_envs!r})")
        if render_mode is not None:
            raise ValueError("render_mode: the vector env does not render; use the single env")
        self.num_envs = num_envs
        self.render_mode = None
        check_options(options)
        self.worlds = make_worlds(num_envs, **options)
        self.single_observation_space = spaces.observation_space(self.worlds)
        self.single_action_space = spaces.action_space(self.worlds)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._seeds = np.zeros(num_envs, dtype=np.int64)
        self._index = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._started = False

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start episodes in every world (or in ``options["reset_mask"]``'s).

        ``seed``: an int s gives world i seed s + i; a list gives each world its seed; None
        continues with each world's next episode (drawing seeds at the first reset).
        """
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)), dtype=bool)
        if options:
            raise ValueError(f"reset: unknown options {sorted(options)} (known: 'reset_mask')")
        if isinstance(seed, int | np.integer):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
            seeds = int(seed) + np.arange(self.num_envs)
        elif seed is not None:
            if len(seed) != self.num_envs:
                raise ValueError(f"reset: {len(seed)} seeds for {self.num_envs} worlds")
            seeds = np.asarray(seed, dtype=np.int64)
        else:
            seeds = None
        rows = np.flatnonzero(mask) if self._started else np.arange(self.num_envs)
        if seeds is not None:
            self._seeds[rows], self._index[rows] = seeds[rows], 0
        elif not self._started:
            self._seeds[:] = self.np_random.integers(0, SEED_LIMIT, self.num_envs)
            self._index[:] = 0
        else:
            self._index[rows] += 1
        self.worlds.start(rows, self._seeds[rows], self._index[rows])
        self._started = True
        self._autoreset[rows] = False
        info = {"seed": self._seeds.copy(), "index": self._index.copy()}
        return self.worlds.observe(), info

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One policy step of every world; worlds whose episode ended last step restart."""
        n = self.num_envs
        reward = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        clearance = np.full(n, np.nan)
        progress = np.zeros(n)
        restart = np.flatnonzero(self._autoreset)
        if restart.size:
            self._index[restart] += 1
            self.worlds.start(restart, self._seeds[restart], self._index[restart])
        rows = np.flatnonzero(~self._autoreset)
        infos: dict[str, Any] = {}
        if rows.size:
            res = self.worlds.step(np.asarray(actions)[rows], rows)
            reward[rows], terminated[rows], truncated[rows] = (
                res.reward,
                res.terminated,
                res.truncated,
            )
            clearance[rows], progress[rows] = res.clearance_m, res.progress_m
            for j in np.flatnonzero(res.terminated | res.truncated):
                i = int(rows[j])
                infos = self._add_info(
                    infos, {"metrics": self.worlds.report(i, bool(res.arrived[j]))}, i
                )
        clearance[restart] = self.worlds.sensed.clearance_m[restart]
        infos["clearance_m"], infos["progress_m"] = clearance, progress
        self._autoreset = terminated | truncated
        return self.worlds.observe(), reward, terminated, truncated, infos
