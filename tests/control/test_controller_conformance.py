"""Every registered controller passes the conformance checks, and the checks catch faults."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mecanav.control.checks import ControllerCheckError, check_controller
from mecanav.control.registry import CONTROLLERS, available_controllers
from mecanav.model.params import RobotParams
from mecanav.types import Reference


@pytest.mark.parametrize("name", available_controllers())
def test_registered_controller_passes_the_checks(name: str) -> None:
    check_controller(name)


@dataclass(frozen=True)
class _NoOptions:
    """The faulty controllers have no options."""


@dataclass
class _Proportional:
    fault: str
    params: RobotParams
    calls: int = 0

    def torque(self, state: np.ndarray, ref: Reference) -> np.ndarray:
        err = ref.pose[:, :1] - state[:, :1]
        if self.fault == "in_place":
            state[:, 0] = 0.0
        if self.fault == "mixes_worlds":
            err = err - np.mean(err)
        if self.fault == "hidden_state":
            self.calls += 1
            err = err * self.calls
        return np.clip(np.repeat(err, 4, axis=1), -1.0, 1.0)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("in_place", "writes into its input"),
        ("mixes_worlds", "alone differs"),
        ("hidden_state", "alone differs|other torques"),
    ],
)
def test_the_checks_catch_a_faulty_controller(fault: str, message: str) -> None:
    name = f"_faulty_{fault}"
    CONTROLLERS.register(name, _NoOptions)(lambda options, params: _Proportional(fault, params))
    try:
        with pytest.raises(ControllerCheckError, match=message):
            check_controller(name)
    finally:
        CONTROLLERS.unregister(name)
