"""The Kalman tracker's adaptive noise: maneuver detection (a disc turning round) and coasting
inflation; their options, both paths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.bounds import field_bounds
from mecanav.perception import make_tracker, perception_config
from mecanav.perception.base import TrackerInput
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.sensing import WorldSnapshot
from mecanav.sensing.sonar import SonarArray, SonarConfig
from mecanav.world.obstacles import ObstacleField, ObstacleSpec, obstacle_states

from .test_kalman_compiled import _inputs

DT = 0.02
TOL = 1e-12
MANEUVER = {"maneuver_chi2": 2.0, "maneuver_noise_m2_s3": 0.5}
"""Options under which the maneuver's noise is added often (the paths' agreement)."""
TURNS = {"maneuver_chi2": 4.0}
"""The settings measured on the turning disc below."""


def test_options_declare_their_ranges() -> None:
    for name in ("maneuver_chi2", "maneuver_noise_m2_s3", "maneuver_window_s"):
        assert field_bounds(KalmanOptions, name) is not None, name
    for bad in (
        {"maneuver_chi2": 0.0},
        {"maneuver_chi2": 2e12},
        {"maneuver_noise_m2_s3": -0.1},
        {"maneuver_window_s": 0.0},
    ):
        with pytest.raises(ValueError, match=next(iter(bad))):
            KalmanOptions(**bad)
    q_pos, q_cross, q_vel = KalmanOptions(
        maneuver_noise_m2_s3=0.3, maneuver_window_s=2.0
    ).maneuver_noise()
    assert (q_pos, q_cross, q_vel) == pytest.approx((0.8, 0.6, 0.6))
    assert KalmanOptions().maneuver_chi2 == 1e12  # off by default


def test_coasting_options_declare_their_ranges() -> None:
    for name in ("coast_noise_factor", "coast_after_s"):
        assert field_bounds(KalmanOptions, name) is not None, name
    for bad in ({"coast_noise_factor": 0.5}, {"coast_after_s": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            KalmanOptions(**bad)
    assert KalmanOptions().coast_noise_factor == 1.0  # off by default


@pytest.mark.parametrize("compiled", [True, False])
def test_coasting_tracks_grow_faster(compiled: bool) -> None:
    after = 0.3
    off, on = _tracker(compiled), _tracker(compiled, coast_noise_factor=50.0, coast_after_s=after)
    n = 6
    s_off, s_on = off.init(n), on.init(n)
    for inp in _inputs(n, 300, SonarConfig(), seed=4):
        seen_before, t_pred = s_on.last_seen_s.copy(), s_on.t_pred_s
        s_off, s_on = off.update(s_off, inp), on.update(s_on, inp)
        differs = ~np.all(np.isclose(s_off.P, s_on.P, rtol=0, atol=0, equal_nan=True), axis=(2, 3))
        if np.any(differs):
            break
    else:
        pytest.fail("the coasting noise never acted")
    # The first difference: only tracks unseen for longer than ``after`` were predicted with
    # the larger noise, and their position variance grew more.
    assert not np.isnan(t_pred)
    assert np.all(inp.t_s - seen_before[differs] > after)
    var_on = s_on.P[..., 0, 0] + s_on.P[..., 1, 1]
    var_off = s_off.P[..., 0, 0] + s_off.P[..., 1, 1]
    assert np.all(var_on[differs] > var_off[differs])


def _patrol_inputs(n: int, ticks: int):
    """A robot standing at the origin (facing +x) and a disc patrolling 0.8-2.2 m ahead of it,
    offset across by a little more in each world; yields (input, true velocities (N, 2))."""
    specs = [
        [ObstacleSpec(0.15, waypoints_m=((0.8, 0.05 * i), (2.2, 0.05 * i)), speed_m_s=0.3)]
        for i in range(n)
    ]
    field = ObstacleField.from_specs(specs)
    sonar = SonarConfig()
    array = SonarArray(sonar, compiled=False)
    seeds = np.arange(n, dtype=np.uint64)
    pose, path = np.zeros((n, 3)), np.tile([0.0, 1.0], (n, 1))
    for k in range(ticks):
        t = k * DT
        centres, velocities = obstacle_states(field, t)
        world = WorldSnapshot(t, centres, velocities, field.radius_m, field.active)
        readings = array.read(pose, world, seeds, k, t - DT, t)
        yield TrackerInput(t, readings, world, pose, pose, path), velocities[:, 0]


def _tracker(compiled: bool, **options):
    config = perception_config(extent="fixed", **options)
    tracker = make_tracker(config, SonarArray(SonarConfig()))
    return tracker if compiled else tracker.with_kernels(False)


def _velocity_errors(options: dict, n: int = 4, ticks: int = 900) -> tuple[np.ndarray, list]:
    """(ticks, n) error of the velocity of the track nearest the disc [m/s] (NaN: none), and
    the tables."""
    tracker = _tracker(True, **options)
    state, errors, tables = tracker.init(n), [], []
    for inp, v_true in _patrol_inputs(n, ticks):
        state = tracker.update(state, inp)
        tracks = tracker.tracks(state)
        tables.append(tracks)
        centre = inp.world.centres_m[:, 0]
        d = np.linalg.norm(tracks.position_m - centre[:, None, :], axis=2)
        d = np.where(tracks.track_id >= 0, d, np.inf)
        j = np.argmin(d, axis=1)
        v = tracks.velocity_m_s[np.arange(n), j]
        err = np.linalg.norm(v - v_true, axis=1)
        errors.append(np.where(np.isfinite(d[np.arange(n), j]), err, np.nan))
    return np.array(errors), tables


def test_compiled_equals_numpy_through_turns() -> None:
    compiled, reference = _tracker(True, **MANEUVER), _tracker(False, **MANEUVER)
    off = _tracker(True)
    n = 3
    sa, sb, so = compiled.init(n), reference.init(n), off.init(n)
    differs = 0
    for k, (inp, _) in enumerate(_patrol_inputs(n, 600)):
        sa, sb, so = compiled.update(sa, inp), reference.update(sb, inp), off.update(so, inp)
        a, b = compiled.tracks(sa), reference.tracks(sb)
        assert np.array_equal(a.track_id, b.track_id), k
        for name in ("position_m", "velocity_m_s", "covariance"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.array_equal(np.isnan(x), np.isnan(y)), (k, name)
            if np.isfinite(y).any():
                assert np.nanmax(np.abs(x - y)) <= TOL, (k, name)
        o = off.tracks(so)
        if not np.array_equal(o.track_id, a.track_id) or not np.allclose(
            o.covariance, a.covariance, equal_nan=True
        ):
            differs += 1
    assert differs > 100  # the option acted on many ticks


def test_turns_correct_the_velocity_sooner() -> None:
    # Measured: 0.284 m/s without, 0.140 m/s with over the 2 s after the turns; 0.042 and
    # 0.066 m/s over the other ticks.
    err_off, _ = _velocity_errors({})
    err_on, _ = _velocity_errors(TURNS)
    # The disc turns at 0.8 and 2.2 m every 4.67 s; the 2 s after each turn of the run.
    t = np.arange(err_off.shape[0]) * DT
    since_turn = (t - 0.0) % (1.4 / 0.3)
    after = (since_turn < 2.0) & (t > 1.0)
    off, on = np.nanmean(err_off[after]), np.nanmean(err_on[after])
    assert on < 0.6 * off, (on, off)
    steady = ~after & (t > 1.0)
    assert np.nanmean(err_on[steady]) < 0.1  # (no velocity noise bought in between)


def test_default_is_unchanged_by_the_option_fields() -> None:
    # maneuver_chi2 at its upper bound is off: the same run as without the option's fields.
    a = _tracker(True)
    b = _tracker(True, maneuver_chi2=1e12, maneuver_noise_m2_s3=5.0)
    assert dataclasses.replace(b.options, maneuver_noise_m2_s3=0.1) == a.options
    sa, sb = a.init(2), b.init(2)
    for inp, _ in _patrol_inputs(2, 200):
        sa, sb = a.update(sa, inp), b.update(sb, inp)
    assert np.array_equal(sa.P, sb.P, equal_nan=True)


def _episode_clearance(family: str, seed: int, index: int, perception: dict) -> float:
    """Least edge-to-edge clearance [m] of a benchmark episode (the standard suite's family
    options, ``priority_active`` with the kalman tracker and the ``perception`` overrides;
    the planner's error floor for moving tracks off, as when these episodes were read)."""
    from mecanav.bench.config import resolve
    from mecanav.bench.episodes import BatchSpec, run_batch

    overrides = {"avoidance": {"track_error_m": 0.0, "track_error_rate_m_s": 0.0}}
    if perception:
        overrides["perception"] = perception
    config = resolve(
        families=[family], methods=["priority_active"], perceptions=["kalman"], runs=1,
        seed=seed, overrides=overrides,
    )  # fmt: skip
    setup = config.families[0]
    spec = BatchSpec(
        family, setup.options, "", "priority_active", "kalman", seed, (index,), config.overrides
    )
    return float(run_batch(spec).rows[0]["min_clearance_m"])


@pytest.mark.parametrize(
    ("index", "perception", "clear_m"),
    [
        # Measured (benchmark seed 100, patrol, default speeds): contact at -0.356 m without
        # the option, 0.162 m clearance with maneuver detection.
        (3, {"maneuver_chi2": 9.0, "maneuver_window_s": 0.3}, 0.1),
        # Contact at -0.408 m without, 0.037 m clearance with coasting inflation.
        (40, {"coast_noise_factor": 10.0}, 0.0),
    ],
)
def test_an_episode_the_option_changes(index: int, perception: dict, clear_m: float) -> None:
    assert _episode_clearance("patrol", 100, index, {}) < 0.0
    assert _episode_clearance("patrol", 100, index, perception) > clear_m
