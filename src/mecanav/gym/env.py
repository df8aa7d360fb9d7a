"""``mecanav/Navigate-v0``: one robot following a path among obstacles, as a Gymnasium Env."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from mecanav.gym import spaces
from mecanav.gym.options import check_options, make_worlds
from mecanav.gym.render import EpisodeTrace

SEED_LIMIT = 2**31 - 1
"""Episode seeds drawn when reset is not given one lie in [0, SEED_LIMIT)."""


class NavigateEnv(gym.Env):
    """One world of :class:`mecanav.gym.core.Worlds` (keyword options in docs/gym.md).

    ``reset(seed=s)`` starts episode 0 of seed ``s``; each later ``reset()`` the next episode
    of the same seed; ``options={"index": i}`` picks episode i. Without any seed, the first
    seed is drawn from the environment's generator.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        check_options(options)
        self.worlds = make_worlds(1, **options)
        self.observation_space = spaces.observation_space(self.worlds)
        self.action_space = spaces.action_space(self.worlds)
        self._seed: int | None = None
        self._index = 0
        self._trace: EpisodeTrace | None = None
        self._window: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; returns (observation, info)."""
        super().reset(seed=seed)
        options = dict(options or {})
        if seed is not None:
            self._seed, self._index = int(seed), 0
        elif self._seed is None:
            self._seed, self._index = int(self.np_random.integers(0, SEED_LIMIT)), 0
        else:
            self._index += 1
        if "index" in options:
            self._index = int(options.pop("index"))
        if options:
            raise ValueError(f"reset: unknown options {sorted(options)} (known: 'index')")
        self.worlds.start(np.array([0]), np.array([self._seed]), np.array([self._index]))
        if self.render_mode is not None:
            self._trace = EpisodeTrace(self.worlds)
        info = {"scenario": self.worlds.scenarios[0].name, "seed": self._seed, "index": self._index}
        return _row(self.worlds.observe()), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One policy step (``action_repeat`` control ticks)."""
        res = self.worlds.step(np.asarray(action)[None], np.array([0]))
        if self._trace is not None:
            self._trace.add(self.worlds)
        info: dict[str, Any] = {
            "clearance_m": float(res.clearance_m[0]),
            "progress_m": float(res.progress_m[0]),
        }
        terminated, truncated = bool(res.terminated[0]), bool(res.truncated[0])
        if terminated or truncated:
            info["metrics"] = self.worlds.report(0, bool(res.arrived[0]))
        if self.render_mode == "human":
            self.render()
        return _row(self.worlds.observe()), float(res.reward[0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The animation's picture of the current tick (rgb_array), or shown in a window."""
        if self._trace is None:
            return None
        frame = self._trace.frame()
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            self._window = plt.imshow(frame)
            plt.axis("off")
        else:
            self._window.set_data(frame)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the window of render_mode = "human"."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window.figure)
            self._window = None


def _row(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v[0] for k, v in obs.items()}
