"""The ``head_on`` family: one obstacle coming straight down the path towards the robot."""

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
class HeadOnOptions(AlongOptions):
    """Head-on approaches: the obstacle moves along -x, against the robot."""


def _draw(o: HeadOnOptions, rng: np.random.Generator) -> Episode | None:
    return along_path_episode(o, rng, direction=-1)


@register_family("head_on", HeadOnOptions)
def head_on(options: HeadOnOptions) -> Family:
    """One obstacle meets the robot head on, a little to the side of the path at most."""
    return DrawnFamily("head_on", options, _draw)
