"""The tracker contract, checked over every registered tracker by name.

A tracker that registers is checked here without further code: a toy one registered in this
file is, and runs from a scenario file; trackers that break the contract fail the checks.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from mecanav.perception import (
    TRACKERS,
    TrackerBase,
    TrackerContext,
    TrackerInput,
    Tracks,
    available_trackers,
)
from mecanav.perception.checks import TrackerCheckError, check_per_world_clocks, check_tracker
from mecanav.perception.geometry import detection_centres
from mecanav.perception.tracks import crossing_direction, readonly, track_table
from mecanav.runner import simulate
from mecanav.scenario.config import load_scenario


@pytest.mark.parametrize("name", available_trackers())
def test_every_registered_tracker_passes_the_checks(name: str) -> None:
    check_tracker(name)


def test_kalman_centre_model_passes_the_checks() -> None:
    check_tracker("kalman", {"measurement_model": "centre"})


@pytest.mark.parametrize(
    ("name", "options"),
    [(name, None) for name in available_trackers()] + [("kalman", {"measurement_model": "centre"})],
)
def test_every_registered_tracker_runs_each_world_on_its_own_clock(name: str, options) -> None:
    """Worlds started at different ticks, updated apart and reset, equal each world alone."""
    check_per_world_clocks(name, options)


@dataclass(frozen=True)
class EchoOptions:
    """Options of the toy tracker."""

    obstacle_radius_m: float = 0.15


@dataclass(frozen=True)
class EchoState:
    """The toy tracker's state: the table of its latest update."""

    t_s: float
    table: Tracks


class EchoTracker(TrackerBase):
    """Toy tracker: one track per sensor, at its latest echo's detection centre, velocity 0."""

    name = "echo"

    def init_state(self, n_worlds: int) -> EchoState:
        ranges = np.full((n_worlds, self.config.max_tracks), np.nan)
        return EchoState(np.nan, self._table(np.nan, ranges, np.zeros((n_worlds, 0, 2)), None))

    def _table(
        self, t: float, ranges: np.ndarray, centres: np.ndarray, path_dir: np.ndarray | None
    ) -> Tracks:
        n, cap = ranges.shape[0], self.config.max_tracks
        valid = np.zeros((n, cap), bool)
        s = min(cap, centres.shape[1])
        valid[:, :s] = np.isfinite(ranges[:, :s])
        position = np.full((n, cap, 2), np.nan)
        position[:, :s] = centres[:, :s]
        position[~valid] = np.nan
        velocity = np.where(valid[..., None], np.zeros((n, cap, 2)), np.nan)
        direction = (
            np.zeros((n, cap), np.int8)
            if path_dir is None
            else crossing_direction(velocity, path_dir, self.config.min_speed_m_s)
        )
        return track_table(
            t,
            track_id=readonly(np.where(valid, np.arange(cap), -1)),
            position_m=readonly(position),
            velocity_m_s=readonly(velocity),
            covariance=readonly(np.full((n, cap, 4, 4), np.nan)),
            birth_s=np.where(valid, t, np.nan),
            n_readings=readonly(valid.astype(np.int64)),
            last_seen_s=readonly(np.where(valid, t, np.nan)),
            direction=readonly(direction),
            radius_m=readonly(np.where(valid, self.options.obstacle_radius_m, np.nan)),
        )

    def update_state(self, state: EchoState, inp: TrackerInput) -> EchoState:
        if inp.t_s < state.t_s:
            raise ValueError("t_s: must not decrease")
        r = np.where(inp.readings.fired, inp.readings.ranges_m, np.nan)
        z = detection_centres(r, inp.pose_est, inp.readings.layout, self.options.obstacle_radius_m)
        return EchoState(inp.t_s, self._table(inp.t_s, r, z, inp.path_dir))

    def table(self, state: EchoState) -> Tracks:
        return state.table


@contextmanager
def registered(name: str, options: type, factory) -> Iterator[None]:
    """``factory`` registered as tracker ``name`` for the duration of the block."""
    TRACKERS.register(name, options)(factory)
    try:
        yield
    finally:
        TRACKERS.unregister(name)


def _echo(options: EchoOptions, context: TrackerContext) -> EchoTracker:
    return EchoTracker(options, context)


def test_a_registered_toy_tracker_is_checked_and_runs_from_a_scenario_file(
    tmp_path: Path,
) -> None:
    with registered("echo", EchoOptions, _echo):
        assert "echo" in available_trackers()
        check_tracker("echo")
        path = tmp_path / "echo.toml"
        text = Path("scenarios/paper_example1.toml").read_text()
        path.write_text(text + '\n[perception]\nmethod = "echo"\nobstacle_radius_m = 0.2\n')
        sc = load_scenario(path)
        assert sc.perception.options == EchoOptions(obstacle_radius_m=0.2)
        sim = dataclasses.replace(sc.simulation, duration_s=2.0)
        rec = simulate(dataclasses.replace(sc, simulation=sim))
        assert np.any(rec.channels["track_id"] >= 0)
    assert "echo" not in available_trackers()


class InPlace(EchoTracker):
    """Breaks purity: changes the previous state's table."""

    def update_state(self, state: EchoState, inp: TrackerInput) -> EchoState:
        new = super().update_state(state, inp)
        state.table.n_readings.flags.writeable = True
        state.table.n_readings[...] += 1
        return new


class Writeable(EchoTracker):
    """Breaks the read-only state: hands out a writeable array."""

    def update_state(self, state: EchoState, inp: TrackerInput) -> EchoState:
        new = super().update_state(state, inp)
        return dataclasses.replace(
            new, table=dataclasses.replace(new.table, age_s=np.array(new.table.age_s))
        )


class Coupled(EchoTracker):
    """Breaks batch independence: every world sees the first world's ranges too."""

    def update_state(self, state: EchoState, inp: TrackerInput) -> EchoState:
        r = inp.readings
        mixed = np.where(np.isnan(r.ranges_m), r.ranges_m[:1], r.ranges_m)
        readings = dataclasses.replace(r, ranges_m=mixed)
        return super().update_state(state, dataclasses.replace(inp, readings=readings))


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (InPlace, "modified the previous state"),
        (Writeable, r"state\.table\.age_s is writeable"),
        (Coupled, "world 1 of the batch against world 1 alone"),
    ],
)
def test_trackers_that_break_the_contract_fail_the_checks(cls: type, message: str) -> None:
    with (
        registered("broken", EchoOptions, lambda options, context: cls(options, context)),
        pytest.raises(TrackerCheckError, match=message),
    ):
        check_tracker("broken")
