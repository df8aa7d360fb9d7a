"""The compiled priority planner against its numpy reference: the reference sampler, one tick
on inputs that exercise every rule, and whole closed-loop runs, within 1e-12 with the same
decisions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.planning.avoidance.base import make_planner
from mecanav.planning.avoidance.checks import check_planner, check_problem
from mecanav.planning.paths import NAMED_PATHS
from mecanav.planning.reference import TimedPolyline
from mecanav.planning.reference_kernel import sample_many
from mecanav.reproduce import with_method
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.sim.simulator import run

TOL = 1e-12


@pytest.mark.parametrize("shape", list(NAMED_PATHS))
@pytest.mark.parametrize("heading", ["tangent", "fixed"])
def test_compiled_sampler_equals_the_reference_sampler(shape: str, heading: str) -> None:
    ref = TimedPolyline(NAMED_PATHS[shape].points_m, 0.28, heading=heading, fixed_heading_rad=0.4)
    t = np.random.default_rng(0).uniform(-1.0, ref.duration_s + 3.0, 3000)
    expected = ref.sample(t)
    got = sample_many(ref.packed(), t)
    np.testing.assert_allclose(got[:, 0:3], expected.pose, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[:, 3:6], expected.velocity, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[:, 6:9], expected.acceleration, rtol=0, atol=TOL)


VARIANTS = [
    ("priority", {}),
    ("priority_predictive", {}),
    ("priority", {"prediction": "straight", "headings": "fine"}),
    ("priority_predictive", {"prediction": "straight", "fallback": "stop"}),
    ("priority_predictive", {"echo_points": False, "escape": False, "trigger": "distance"}),
    ("priority", {"max_offset_m": 0.05, "min_hold_s": 0.0, "echo_extra_m": 0.1}),
    ("priority_predictive", {"headings": "hurry"}),
]


def _tick_by_tick(name: str, options: dict, blind: bool) -> int:
    """Plan the check problem with both kernels; returns the number of non-tracking ticks."""
    problem = check_problem(n_worlds=9, n_ticks=50, seed=4)
    a = make_planner(name, {**options, "kernel": "numba"}, problem.context)
    b = make_planner(name, {**options, "kernel": "numpy"}, problem.context)
    sa, sb, engaged = a.init(9), b.init(9), 0
    for inp in problem.inputs:
        if blind:
            inp = dataclasses.replace(inp, tracks=None, ranges=None)
        sa, oa = a.plan(sa, inp)
        sb, ob = b.plan(sb, inp)
        for x, y in zip(
            (oa.reference.pose, oa.reference.velocity, oa.reference.acceleration, oa.path_dir),
            (ob.reference.pose, ob.reference.velocity, ob.reference.acceleration, ob.path_dir),
            strict=True,
        ):
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL)
        np.testing.assert_array_equal(oa.mode, ob.mode)
        np.testing.assert_array_equal(oa.progress_s, ob.progress_s)
        for f in dataclasses.fields(sa):
            x, y = getattr(sa, f.name), getattr(sb, f.name)
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            if x.dtype.kind == "f":
                np.testing.assert_allclose(x, y, rtol=0, atol=TOL, err_msg=f.name)
            else:
                np.testing.assert_array_equal(x, y, err_msg=f.name)
        engaged += int(np.count_nonzero(oa.mode))
    return engaged


@pytest.mark.parametrize(("name", "options"), VARIANTS)
def test_compiled_tick_equals_the_numpy_tick(name: str, options: dict) -> None:
    assert _tick_by_tick(name, options, blind=False) > 0  # the worlds do avoid
    assert _tick_by_tick(name, options, blind=True) == 0  # nothing seen, nothing avoided


@pytest.mark.parametrize("name", ["priority", "priority_predictive"])
def test_the_numpy_kernel_passes_the_checks(name: str) -> None:
    check_planner(name, {"kernel": "numpy"}, n_ticks=20)


@pytest.mark.parametrize("method", ["priority", "priority_predictive"])
def test_closed_loop_runs_agree_between_the_kernels(method: str) -> None:
    base = with_method(straight_base(length_m=2.0), method)
    crossings = [Crossing(0.2, 1, 1.0, 1.0, 1), Crossing(0.35, -1, 0.9, 0.5, 2)]
    recs = {}
    for kernel in ("numba", "numpy"):
        options = dataclasses.replace(base.avoidance.options, kernel=kernel)
        sc = dataclasses.replace(
            base, avoidance=dataclasses.replace(base.avoidance, options=options)
        )
        worlds = [crossing_scenario(sc, c) for c in crossings]
        recs[kernel] = run(build_batch(worlds), worlds[0].simulation)
    a, b = recs["numba"], recs["numpy"]
    assert len(a.t) == len(b.t)
    for key in ("state", "ref", "torque", "progress", "track_pos"):
        np.testing.assert_allclose(a.channels[key], b.channels[key], rtol=0, atol=TOL, err_msg=key)
    np.testing.assert_array_equal(a.channels["mode"], b.channels["mode"])
    assert np.any(a.channels["mode"] != 0)
