"""The ``paper`` family: the paper's two examples as shipped with the package.

Episode i is example ``examples[i % len(examples)]`` with a drawn simulation seed (the sonar
noise and dropouts differ between episodes; the obstacles do not). The two examples follow
different paths, so a benchmark batch of this family holds one simulator batch per example.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from mecanav.scenario.build import make_reference
from mecanav.scenario.config import Scenario, load_scenario
from mecanav.scenario.families.base import (
    Episode,
    Family,
    common_params,
    episode_rng,
    register_family,
    sim_seed,
)

EXAMPLE_FILES = {1: "paper_example1.toml", 2: "paper_example2.toml"}
"""The packaged scenario file of each example."""


@dataclass(frozen=True)
class PaperOptions:
    """Which of the paper's examples the episodes cycle through."""

    examples: tuple[int, ...] = (1, 2)
    """Example numbers (1: two moving obstacles, 2: four static ones)."""
    time_limit_factor: float = 2.0
    """Time limit as a multiple of the reference's duration."""

    def __post_init__(self) -> None:
        if not self.examples or any(e not in EXAMPLE_FILES for e in self.examples):
            raise ValueError(
                f"examples: must be a non-empty list of 1 and 2 (got {self.examples!r})"
            )
        if not self.time_limit_factor >= 1.0:
            raise ValueError(f"time_limit_factor: must be >= 1 (got {self.time_limit_factor!r})")


@functools.cache
def example_scenario(number: int) -> Scenario:
    """Example ``number`` as its packaged scenario file says."""
    return load_scenario(
        Path(str(resources.files("mecanav") / "scenarios" / EXAMPLE_FILES[number]))
    )


@dataclass(frozen=True)
class PaperFamily:
    """The examples in turn: episode i is ``examples[i % len(examples)]``."""

    name: str
    options: PaperOptions

    def episode(self, seed: int, index: int) -> Episode:
        """Episode ``index``: its example follows from the index, its seed from (seed, index)."""
        number = self.options.examples[index % len(self.options.examples)]
        base = example_scenario(number)
        ref = make_reference(base.path)
        seed_i = sim_seed(episode_rng(self.name, seed, index))
        limit = self.options.time_limit_factor * ref.duration_s
        sim = dataclasses.replace(base.simulation, seed=seed_i, duration_s=limit)
        scenario = dataclasses.replace(base, name=f"{self.name}_{index}", simulation=sim)
        speed = ref.length_m / ref.duration_s
        params = common_params(scenario.obstacles, speed, seed_i) | {"example": number}
        return Episode(scenario, params)


@register_family("paper", PaperOptions)
def paper(options: PaperOptions) -> Family:
    """The paper's Example 1 (two moving obstacles) and Example 2 (four static ones)."""
    return PaperFamily("paper", options)
