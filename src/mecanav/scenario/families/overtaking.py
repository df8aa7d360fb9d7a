"""The ``overtaking`` family: a slower obstacle ahead, moving the same way as the robot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.scenario.families.base import (
    AlongOptions,
    DrawnFamily,
    Episode,
    Family,
    along_path_episode,
    register_family,
)


@dataclass(frozen=True)
class OvertakingOptions(AlongOptions):
    """The robot catches up with a slower obstacle; its speed range stays below the robot's."""

    speed_m_s: tuple[float, float] = (0.05, 0.2)
    """Obstacle speed range [m/s]; its upper end must be below ``robot_speed_m_s``."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.speed_m_s[1] < self.robot_speed_m_s:
            raise ValueError(
                f"speed_m_s: must stay below robot_speed_m_s = {self.robot_speed_m_s} "
                f"(got {self.speed_m_s!r})"
            )


def _draw(o: OvertakingOptions, rng: np.random.Generator) -> Episode | None:
    return along_path_episode(o, rng, direction=1)


@register_family("overtaking", OvertakingOptions)
def overtaking(options: OvertakingOptions) -> Family:
    """A slower obstacle ahead on the path, going the same way: the robot must pass it."""
    return DrawnFamily("overtaking", options, _draw)
