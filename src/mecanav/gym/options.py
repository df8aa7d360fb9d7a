"""The keyword options both environments take, turned into the objects of :mod:`mecanav.gym.core`."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from mecanav.gym.core import EpisodeSource, RewardWeights, Worlds
from mecanav.planning.avoidance.policy import PolicyOptions
from mecanav.scenario.validate import check_keys


def _build(cls: type, values: dict[str, Any] | None, where: str) -> Any:
    """``cls(**values)``, refusing unknown keys with the nearest valid one."""
    values = dict(values or {})
    check_keys(values, [f.name for f in dataclasses.fields(cls)], where)
    return cls(**values)


def check_options(options: dict[str, Any]) -> None:
    """Refuse an unknown keyword option of the environments, naming the nearest valid one.

    Raises:
        ValueError: for a key :func:`make_worlds` does not take.
    """
    import inspect

    names = [p for p in inspect.signature(make_worlds).parameters if p != "n_worlds"]
    check_keys(options, names, "")


def make_worlds(
    n_worlds: int,
    family: str = "oblique",
    family_options: Any = None,
    scenario: str | Path | None = None,
    action_repeat: int = 1,
    action_type: str = "velocity",
    obstacle_slots: int = 0,
    reward: dict[str, float] | None = None,
    command: dict[str, Any] | None = None,
    terminate_on_contact: bool = True,
    tracker: str | None = None,
) -> Worlds:
    """The worlds of an environment from its keyword options (see docs/gym.md).

    Raises:
        ValueError: for an unknown family, option or bad value.
    """
    if not isinstance(obstacle_slots, int) or obstacle_slots < 0:
        raise ValueError(f"obstacle_slots: must be an integer >= 0 (got {obstacle_slots!r})")
    return Worlds(
        EpisodeSource(family, family_options, scenario),
        n_worlds,
        _build(PolicyOptions, command, "command"),
        _build(RewardWeights, reward, "reward"),
        action_repeat=action_repeat,
        action_type=action_type,
        obstacle_slots=obstacle_slots,
        terminate_on_contact=terminate_on_contact,
        tracker=tracker,
    )
