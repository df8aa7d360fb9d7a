"""The channels of a record made from others after the run: each tick's wheel speeds (from
the state) and the torques the motors applied (the command through the motor envelope)."""

from __future__ import annotations

import numpy as np

from mecanav.model import dynamics
from mecanav.model.params import RobotParams
from mecanav.sim.faults import FaultSchedule, wheel_factors
from mecanav.sim.recording import Recording

DERIVE_ROWS = 32768
"""Rows (ticks times worlds) of the record whose wheel speeds and torques are made in one
piece: a long run of many worlds is made in pieces of about this many rows, whose
temporaries (a few MB each for the whole record of a thousand worlds) are then reused
instead of each taking fresh memory from the system."""


def derive_channels(rec: Recording, params: RobotParams, faults: FaultSchedule | None) -> None:
    """Wheel speeds and applied torques for every tick, vectorized over pieces of at most
    :data:`DERIVE_ROWS` rows (elementwise: each row's numbers are its own), a wheel fault
    scaling the command before the motor envelope, as in the integrate phase."""
    if "command" not in rec.channels:
        return
    state, command = rec.channels["state"], rec.channels.pop("command")
    factors = wheel_factors(faults, rec.t)
    if factors is not None:
        command = command * factors
    n_ticks, n = state.shape[:2]
    step = max(1, DERIVE_ROWS // max(n, 1))
    if step >= n_ticks:
        speed, torque = _piece(state, command, params)
    else:
        speed, torque = np.empty((n_ticks, n, 4)), np.empty(command.shape)
        for a in range(0, n_ticks, step):  # (the same numbers, row by row, in pieces)
            b = min(a + step, n_ticks)
            speed[a:b], torque[a:b] = _piece(state[a:b], command[a:b], params)
    rec.channels["wheel_speed"], rec.channels["torque"] = speed, torque


def _piece(
    state: np.ndarray, command: np.ndarray, params: RobotParams
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (T, N, 4) and applied torques (T, N, 4) of ticks' states (T, N, 6) and
    commands (T, N, 4): :func:`dynamics.applied_torque` of the same rows, with the wheel
    speeds made once."""
    speeds = dynamics.wheel_speeds(state.reshape(-1, 6), params)
    applied = dynamics.motor_envelope(command.reshape(-1, 4), speeds, params)
    return speeds.reshape(*state.shape[:2], 4), applied.reshape(command.shape)
