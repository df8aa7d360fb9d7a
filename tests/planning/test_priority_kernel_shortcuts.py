"""The compiled priority planner's shortcuts give the plain loops' numbers bit for bit: the
closest approach that takes a hypot only near the least squared distance (and divides only
where the segment's fraction is not clipped), the path samples reused at equal times, the
candidates an echo blocks left without their closest approaches until their score is read,
and the batch spread over threads in spans."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from mecanav import threads
from mecanav.planning.avoidance import priority_kernels as k
from mecanav.planning.avoidance import priority_rollouts as r
from mecanav.planning.avoidance.base import make_planner
from mecanav.planning.avoidance.checks import check_problem
from mecanav.planning.reference import TimedPolyline
from mecanav.reproduce import with_method
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.sim.simulator import run
from mecanav.types import AVOIDING

TS = np.linspace(0.0, 3.0, 7)


def _same_bits(a: object, b: object) -> bool:
    """Equal floats, NaN included, and the same sign of zero."""
    return np.array_equal(np.asarray(a, float).view(np.int64), np.asarray(b, float).view(np.int64))


def _cases(rng: np.random.Generator) -> list[tuple[np.ndarray, tuple[float, ...]]]:
    """Rollouts (M, 2) and moving points: random ones at several scales, exact ties, a NaN
    and an infinity."""
    cases = []
    for scale in (1e-160, 1e-3, 1.0, 1e3, 1e150):
        for _ in range(300):
            robot = np.cumsum(rng.normal(size=(len(TS), 2)), axis=0) * scale
            point = tuple(rng.normal(size=4) * scale)
            cases.append((robot, point))
    vee = np.array([[-1.0, 1.0], [1.0, 1.0], [-1.0, 1.0], [1.0, 1.0], [3, 1], [5, 1], [7, 1]])
    cases.append((vee, (0.0, 0.0, 0.0, 0.0)))  # segments 0, 1 and 2 tie at distance 1
    still = np.ones((len(TS), 2))
    cases.append((still, (0.0, 0.0, 0.0, 0.0)))  # every segment ties
    nan = np.ones((len(TS), 2))
    nan[3, 1] = np.nan
    cases.append((nan, (0.0, 0.0, 0.1, 0.0)))
    inf = np.ones((len(TS), 2))
    inf[2, 0] = np.inf
    cases.append((inf, (0.0, 0.0, 0.1, 0.0)))
    return cases


def test_the_closest_approach_equals_the_reference_loop_bit_for_bit() -> None:
    sq = np.zeros((len(TS), 4))
    for robot, point in _cases(np.random.default_rng(3)):
        expected = r._closest_exact(robot, *point, TS)
        got = r._closest_along(robot, *point, TS, sq)
        assert _same_bits(got, expected), (robot, point, got, expected)
    vee = _cases(np.random.default_rng(0))[-4][0]
    assert r._closest_along(vee, 0.0, 0.0, 0.0, 0.0, TS, sq) == (1.0, 0.25)  # the first tie


def test_the_clipped_fraction_without_its_division_is_the_clipped_quotient() -> None:
    rng = np.random.default_rng(11)
    tiny, huge = 5e-324, 1.7976931348623157e308
    nums = [0.0, -0.0, 1.0, -1.0, tiny, -tiny, 1e-300, -1e-300, 1e-310, -1e-310, huge, -huge,
            np.inf, -np.inf, np.nan, 1e-12, -1e-12, 1.0 - 1e-16, 1.0 + 2e-16]  # fmt: skip
    dens = [1e-12, 1.0, 1e300, huge, np.inf, np.nan, 2.5, 1e-12 * (1.0 + 2e-16)]
    nums += list(rng.normal(size=400) * 10.0 ** rng.integers(-320, 300, size=400))
    dens += list(np.abs(rng.normal(size=40)) * 10.0 ** rng.integers(-12, 300, size=40))
    for den in dens:
        for num in [*nums, den, -den, np.nextafter(den, 0.0), -den * 1e-300]:
            with np.errstate(all="ignore"):
                expected = r._clip(np.float64(num) / np.float64(den), 0.0, 1.0)
            assert _same_bits(r._fraction(num, den), expected), (num, den)
    assert r._fraction(2.0, 1.0) == 1.0 and r._fraction(-2.0, 1.0) == 0.0


@pytest.mark.parametrize("heading", ["tangent", "fixed"])
def test_path_samples_reused_at_equal_times_are_the_samples(heading: str) -> None:
    ref = TimedPolyline(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.5]]), 0.28, heading=heading)
    packed, end = ref.packed(), ref.duration_s
    tangent = heading == "tangent"
    rates = [0.0, 6.123e-17, 0.4, 1.0, -0.5, 1.0, 0.5]
    for progress in (0.0, 0.3, ref.duration_s - 0.2, ref.duration_s, ref.duration_s + 1.0):
        memo, n_memo = np.zeros((4, 5)), 0
        for rate in rates:
            got, alone = np.zeros((len(TS), 4)), np.zeros((len(TS), 4))
            n_memo = r._path_samples(packed, TS, progress, rate, end, tangent, got, memo, n_memo)
            r._path_samples(packed, TS, progress, rate, end, tangent, alone, np.zeros((0, 5)), 0)
            assert _same_bits(got, alone)
        assert n_memo >= 1  # the reference's ends were sampled once and reused


def _kernel_args(n: int) -> list[tuple]:
    """The kernel's arguments over the ticks of the check problem (planned serially)."""
    problem = check_problem(n_worlds=n, n_ticks=40, seed=4)
    planner = make_planner("priority_predictive", {"kernel": "numba"}, problem.context)
    state, out = planner.init(n), []
    for inp in problem.inputs:
        out.append(planner._compiled.args(state, inp))
        state, _ = planner.plan(state, inp)
    return out


def _flat(result: tuple) -> list[np.ndarray]:
    return [*result[0], *result[1:]]


def test_the_threaded_kernel_equals_the_serial_loop_bit_for_bit() -> None:
    engaged = 0
    for args in _kernel_args(9):
        serial = _flat(k.plan_batch(*args))
        engaged += int(np.count_nonzero(serial[4]))
        for n_spans in (1, 2, 4, 9):
            spread = _flat(k.plan_batch_threads(*args, n_spans))
            for a, b in zip(serial, spread, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))
    assert engaged > 0  # the worlds do avoid


PER_WORLD = (*range(9), *range(12, 21))
"""The positions of plan_batch's per-world arguments (first axis N)."""


def _variants(args: tuple) -> list[tuple]:
    """The kernel's arguments as recorded, then with every world avoiding and due to choose
    again, then that with echoes near in half the worlds (sonars 0-2 at 0.2 m), with the
    "best" fallback off (stop), and cornered (:func:`_cornered`)."""
    engaged = list(args)
    engaged[5] = np.full_like(args[5], AVOIDING)
    engaged[8] = np.full_like(args[8], 10.0)
    echoes = list(engaged)
    echoes[20] = args[20].copy()
    echoes[20][::2, :3] = 0.2
    stop = list(echoes)
    stop[27] = args[27].copy()
    stop[27][k.F_BEST] = 0
    return [args, tuple(engaged), tuple(echoes), tuple(stop), _cornered(echoes)]


def _cornered(args: list) -> tuple:
    """Every world with an echo at 0.2 m on every sonar and a track 0.3 m ahead coming at
    0.5 m/s: no candidate is feasible, so the fallback reads every score."""
    out = list(args)
    pose = args[12]
    out[13], out[14] = args[13].copy(), args[14].copy()
    out[15], out[16] = args[15].copy(), args[16].copy()
    out[17], out[18] = args[17].copy(), args[18].copy()
    out[13][:, 0], out[14][:, 0], out[18][:, 0] = 99, 10, 5.0
    out[15][:, 0] = pose[:, :2] + [0.3, 0.0]
    out[16][:, 0] = [-0.5, 0.0]
    out[17][:, 0] = np.eye(4) * 1e-4
    out[20] = np.full_like(args[20], 0.2)
    return tuple(out)


def _with_flag(args: tuple, flag: int, value: int) -> tuple:
    flg = args[27].copy()
    flg[flag] = value
    return (*args[:27], flg)


def test_candidates_an_echo_blocks_left_until_read_change_no_bit() -> None:
    """A candidate an echo blocks is infeasible before its closest approaches are taken, and
    they are taken only if the fallback reads its score (``F_DEFER``): the same bits as every
    candidate evaluated in full. Each world's rows are also those of the world planned in a
    batch of its own (the batch's other worlds change none of its numbers)."""
    near = 0
    for args in _kernel_args(9)[::3]:
        assert args[27][k.F_DEFER] == 1  # the planner defers
        for variant in _variants(args):
            full = _flat(k.plan_batch(*_with_flag(variant, k.F_DEFER, 0)))
            deferred = _flat(k.plan_batch(*variant))
            for a, b in zip(full, deferred, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))
            for w in (0, 4, 7):
                alone = [x[w : w + 1] if i in PER_WORLD else x for i, x in enumerate(variant)]
                one = _flat(k.plan_batch(*alone))
                for a, b in zip(deferred, one, strict=True):
                    assert np.array_equal(a[w : w + 1].view(np.uint8), b.view(np.uint8))
            near += int(np.count_nonzero(variant[20] < variant[26][k.P_ECHO_MARGIN]))
    assert near > 0  # echoes do block


def test_a_run_on_two_threads_records_the_serial_run(monkeypatch: pytest.MonkeyPatch) -> None:
    base = with_method(straight_base(length_m=2.0), "priority_predictive")
    crossings = [Crossing(0.2, 1, 1.0, 1.0, 1), Crossing(0.35, -1, 0.9, 0.5, 2)] * 2
    worlds = [crossing_scenario(base, c) for c in crossings]
    cfg = dataclasses.replace(worlds[0].simulation, duration_s=4.0)
    recs = []
    monkeypatch.setattr(threads, "MIN_WORLDS", 2)
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")  # (restored after the test)
    for n in (1, 2):
        threads.set_kernel_threads(n)
        try:
            recs.append(run(build_batch(worlds), cfg))
        finally:
            threads.set_kernel_threads(None)
    a, b = recs
    assert a.channels.keys() == b.channels.keys()
    for key, x in a.channels.items():
        assert np.array_equal(x, b.channels[key], equal_nan=True), key
    assert np.any(a.channels["mode"] != 0)


def test_threads_come_from_the_environment_or_the_setter(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(threads.THREADS_ENV, raising=False)
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    assert threads.kernel_threads() == 1 and threads.spans(4096) == 1
    assert "OMP_WAIT_POLICY" not in os.environ  # the serial loop starts no threads
    monkeypatch.setenv(threads.THREADS_ENV, "2")
    assert threads.kernel_threads() == 2
    assert threads.spans(threads.MIN_WORLDS) == 2 and threads.spans(threads.MIN_WORLDS - 1) == 1
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"  # numba's threads sleep between ticks
    monkeypatch.setenv(threads.THREADS_ENV, "many")
    assert threads.kernel_threads() == 1
    threads.set_kernel_threads(3)
    try:
        assert threads.kernel_threads() == 3
        with pytest.raises(ValueError, match="threads"):
            threads.set_kernel_threads(0)
    finally:
        threads.set_kernel_threads(None)
    assert os.environ[threads.THREADS_ENV] == "many" and threads.kernel_threads() == 1
