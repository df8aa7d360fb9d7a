"""Registry of tracking controllers, chosen by name from the scenario's ``[controller]`` table."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mecanav.control.backstepping import BacksteppingGains, Reference, backstepping_torque
from mecanav.model.params import RobotParams


class Controller(Protocol):
    """Maps the robot state and the reference of N worlds to wheel torques."""

    def torque(self, state: np.ndarray, ref: Reference) -> np.ndarray:
        """Wheel torques [N m] (N, 4) for states (N, 6)."""
        ...


ControllerFactory = Callable[[Any, RobotParams], Controller]


@dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: its options dataclass and the factory taking them."""

    options: type
    factory: ControllerFactory


_REGISTRY: dict[str, ControllerEntry] = {}


def register_controller(
    name: str, options: type
) -> Callable[[ControllerFactory], ControllerFactory]:
    """Decorator adding a controller factory under ``name``, configured by ``options``."""

    def wrap(factory: ControllerFactory) -> ControllerFactory:
        _REGISTRY[name] = ControllerEntry(options, factory)
        return factory

    return wrap


def controller_entry(name: str) -> ControllerEntry:
    """The registry entry for ``name``.

    Raises:
        ValueError: if no controller has that name.
    """
    if name not in _REGISTRY:
        raise ValueError(
            f"method: unknown controller {name!r} (available: {', '.join(available_controllers())})"
        )
    return _REGISTRY[name]


def available_controllers() -> tuple[str, ...]:
    """Names of the registered controllers."""
    return tuple(sorted(_REGISTRY))


def make_controller(name: str, options: Any, params: RobotParams) -> Controller:
    """Build the controller registered as ``name``; ``options`` is its options object or a dict.

    Raises:
        ValueError: if no controller has that name.
    """
    entry = controller_entry(name)
    if isinstance(options, Mapping):
        options = entry.options(**options)
    return entry.factory(options, params)


@dataclass(frozen=True)
class BacksteppingController:
    """The corrected backstepping law of the paper through the full dynamics."""

    gains: BacksteppingGains
    params: RobotParams

    def torque(self, state: np.ndarray, ref: Reference) -> np.ndarray:
        """Wheel torques [N m] (N, 4)."""
        return backstepping_torque(state, ref, self.gains, self.params)


@register_controller("backstepping", BacksteppingGains)
def _backstepping(options: BacksteppingGains, params: RobotParams) -> Controller:
    return BacksteppingController(options, params)
