"""mecanav.sim.derived: the record's wheel speeds and torques, made in pieces of ticks, are
the numbers of one pass over the whole record (and of the model's functions row by row)."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.model import dynamics
from mecanav.model.params import RobotParams
from mecanav.sim import derived
from mecanav.sim.recording import Recording


def _record(rng: np.random.Generator, n_ticks: int, n: int) -> Recording:
    state = rng.normal(size=(n_ticks, n, 6)) * [1.0, 1.0, 3.0, 0.5, 0.5, 1.0]
    command = rng.normal(size=(n_ticks, n, 4)) * 3.0
    command[1, 0, 2] = np.nan
    chans = {"state": state, "command": command}
    return Recording(np.arange(n_ticks) * 0.02, chans, np.zeros(n, bool), np.zeros(n, int))


@pytest.mark.parametrize(
    ("n_ticks", "n", "rows"), [(9, 5, 10), (9, 5, 1), (12, 70, 140), (3, 2, 10**9)]
)
def test_pieces_give_the_whole_record_s_numbers(
    monkeypatch, n_ticks: int, n: int, rows: int
) -> None:
    params = RobotParams()
    rec = _record(np.random.default_rng(n_ticks + n), n_ticks, n)
    state, command = rec.channels["state"].copy(), rec.channels["command"].copy()
    monkeypatch.setattr(derived, "DERIVE_ROWS", rows)
    derived.derive_channels(rec, params, None)
    speeds = dynamics.wheel_speeds(state.reshape(-1, 6), params)
    applied = dynamics.motor_envelope(command.reshape(-1, 4), speeds, params)
    assert "command" not in rec.channels
    assert rec.channels["wheel_speed"].tobytes() == speeds.tobytes()
    assert rec.channels["torque"].tobytes() == applied.tobytes()
    assert rec.channels["wheel_speed"].shape == rec.channels["torque"].shape == (n_ticks, n, 4)
    for k in (0, n_ticks - 1):  # and row by row, as a batch of one world
        for i in (0, n - 1):
            one = dynamics.wheel_speeds(state[k, i : i + 1], params)
            assert rec.channels["wheel_speed"][k, i].tobytes() == one[0].tobytes()
