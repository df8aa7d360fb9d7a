"""Registry of tracking controllers, chosen by name from the scenario's ``[controller]`` table."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mecanav.control.backstepping import BacksteppingGains, backstepping_torque
from mecanav.model.params import RobotParams
from mecanav.registry import Registry
from mecanav.types import Reference


class Controller(Protocol):
    """Maps the robot state and the reference of N worlds to wheel torques."""

    def torque(self, state: np.ndarray, ref: Reference) -> np.ndarray:
        """Wheel torques [N m] (N, 4) for states (N, 6)."""
        ...


ControllerFactory = Callable[[Any, RobotParams], Controller]
CONTROLLERS: Registry[ControllerFactory] = Registry("controller")

register_controller = CONTROLLERS.register
controller_entry = CONTROLLERS.entry
available_controllers = CONTROLLERS.names


def make_controller(name: str, options: Any, params: RobotParams) -> Controller:
    """Build the controller registered as ``name``; ``options`` is its options object or a dict.

    Raises:
        ValueError: if no controller has that name.
    """
    return CONTROLLERS.make(name, options, params)


@dataclass(frozen=True)
class BacksteppingController:
    """The corrected backstepping law of the paper through the full dynamics."""

    gains: BacksteppingGains
    params: RobotParams
    compiled: bool = True
    """Use the numba kernel (else the numpy reference, ``backstepping_torque``)."""

    def torque(self, state: np.ndarray, ref: Reference) -> np.ndarray:
        """Wheel torques [N m] (N, 4)."""
        if self.compiled:
            if not _COMPILED:  # numba loads only when a compiled controller first runs
                from mecanav.control.compiled import backstepping_torque_compiled

                _COMPILED.append(backstepping_torque_compiled)
            return _COMPILED[0](state, ref, self.gains, self.params)
        return backstepping_torque(state, ref, self.gains, self.params)

    def law_constants(self) -> np.ndarray | None:
        """The compiled law's constant vector, for a kernel that runs it in a loop of its own
        (:mod:`mecanav.control.actuation`); None on the numpy reference."""
        if not self.compiled:
            return None
        from mecanav.control.compiled import law_constants

        return law_constants(self.gains, self.params)


_COMPILED: list = []
"""The compiled control law, once imported."""


def with_kernels(controller: Controller, compiled: bool) -> Controller:
    """The same controller on compiled kernels or on the numpy reference, where it has both."""
    if dataclasses.is_dataclass(controller) and hasattr(controller, "compiled"):
        return dataclasses.replace(controller, compiled=compiled)
    return controller


@register_controller("backstepping", BacksteppingGains)
def _backstepping(options: BacksteppingGains, params: RobotParams) -> Controller:
    return BacksteppingController(options, params)
