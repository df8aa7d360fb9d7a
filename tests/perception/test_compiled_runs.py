"""Whole runs on the compiled sonar and tracker against the numpy reference (short runs).

Both paper examples with both avoidance variants, and a batch of crossings: every recorded
channel equal within 1e-12 (NaN where NaN), and world i of the batch equal to world i alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.perception.base import with_kernels as tracker_kernels
from mecanav.reproduce import packaged_scenario, with_method
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import Scenario, load_scenario
from mecanav.scenario.families import crossing_scenario, crossing_sweep, straight_base
from mecanav.sensing.base import with_kernels as sensor_kernels
from mecanav.sim.recording import Recording
from mecanav.sim.simulator import Batch, run

TOL = 1e-12


def _short(s: Scenario, duration_s: float) -> Scenario:
    return dataclasses.replace(
        s, simulation=dataclasses.replace(s.simulation, duration_s=duration_s)
    )


def _on(batch: Batch, compiled: bool) -> Batch:
    return dataclasses.replace(
        batch,
        sensor=sensor_kernels(batch.sensor, compiled),
        tracker=tracker_kernels(batch.tracker, compiled),
    )


def _assert_close(a: Recording, b: Recording) -> None:
    assert a.channels.keys() == b.channels.keys()
    for key, x in a.channels.items():
        y = b.channels[key]
        assert x.shape == y.shape, key
        if x.dtype.kind != "f":
            assert np.array_equal(x, y), key
            continue
        assert np.array_equal(np.isnan(x), np.isnan(y)), key
        if np.isfinite(y).any():
            assert np.nanmax(np.abs(x - y)) <= TOL, key


@pytest.mark.parametrize("example", ["paper_example1.toml", "paper_example2.toml"])
@pytest.mark.parametrize("method", ["priority", "priority_predictive"])
def test_paper_examples_equal_on_both_paths(example: str, method: str) -> None:
    s = _short(with_method(load_scenario(packaged_scenario(example)), method), 4.0)
    batch = build_batch([s])
    a, b = run(_on(batch, True), s.simulation), run(_on(batch, False), s.simulation)
    _assert_close(a, b)
    assert np.any(a.channels["track_id"] >= 0)  # the tracker had something to do


def test_crossing_batch_equal_on_both_paths_and_alone() -> None:
    base = with_method(straight_base(), "priority_predictive")
    worlds = [crossing_scenario(base, c) for c in crossing_sweep(64, np.random.default_rng(3))]
    worlds = [_short(s, 4.0) for s in worlds]
    batch, cfg = build_batch(worlds), worlds[0].simulation
    a, b = run(_on(batch, True), cfg), run(_on(batch, False), cfg)
    _assert_close(a, b)
    assert np.any(a.channels["track_id"] >= 0)
    for i in (0, 41):
        alone = run(_on(build_batch([worlds[i]]), True), cfg)
        for key, x in alone.channels.items():
            assert np.array_equal(x[:, 0], a.channels[key][:, i], equal_nan=True), key
