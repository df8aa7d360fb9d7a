"""The ``overtaken`` family: a faster obstacle from behind, where the sonars do not look."""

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
class OvertakenOptions(AlongOptions):
    """A faster obstacle catches up with the robot; its speed range stays above the robot's."""

    speed_m_s: tuple[float, float] = (0.35, 0.6)
    """Obstacle speed range [m/s]; its lower end must be above ``robot_speed_m_s``."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.speed_m_s[0] > self.robot_speed_m_s:
            raise ValueError(
                f"speed_m_s: must stay above robot_speed_m_s = {self.robot_speed_m_s} "
                f"(got {self.speed_m_s!r})"
            )


def _draw(o: OvertakenOptions, rng: np.random.Generator) -> Episode | None:
    return along_path_episode(o, rng, direction=1)


@register_family("overtaken", OvertakenOptions)
def overtaken(options: OvertakenOptions) -> Family:
    """A faster obstacle comes from behind along the path and catches up with the robot."""
    return DrawnFamily("overtaken", options, _draw)
