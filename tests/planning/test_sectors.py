"""The visibility record over bearing sectors: what a reading verifies, what it does not, and
how the verified free space ages."""

from __future__ import annotations

import numpy as np

from mecanav.planning.avoidance import sectors as sec
from mecanav.sensing.layout import SonarLayout

LAYOUT = SonarLayout.paper()
POINTING = np.asarray(LAYOUT.pointing_angle_rad)
HALF_FOV = np.deg2rad(7.5)


def _observe(ranges, fired, ok=None, heading=0.0, rec=None, t=1.0):
    ranges = np.atleast_2d(np.asarray(ranges, dtype=float))
    n = ranges.shape[0]
    rec = sec.empty_record(n, 48) if rec is None else rec
    return sec.observe(
        rec, t, np.full(n, heading), ranges, np.atleast_2d(fired), ok, POINTING,
        LAYOUT.mount_radius_m, HALF_FOV, 4.0,
    )  # fmt: skip


def _sector(bearing_deg: float) -> int:
    return int(np.deg2rad(bearing_deg % 360) // (2 * np.pi / 48))


def test_silence_is_free_only_inside_the_cones() -> None:
    rec = _observe([np.nan] * 6, [True] * 6)
    for bearing in (0.0, 45.0, -45.0, 90.0, -90.0):
        assert rec.free_m[0, _sector(bearing + 1.0)] == 4.25
    for blind in (25.0, -25.0, 65.0, -65.0, 180.0, 135.0):
        assert rec.free_m[0, _sector(blind)] == 0.0
        assert rec.seen_s[0, _sector(blind)] == -np.inf
    seen = np.isfinite(rec.seen_s[0])
    assert 0 < seen.sum() < 48 / 3  # six 15° cones: well under a third of the circle


def test_an_echo_verifies_up_to_its_range_and_marks_the_sector() -> None:
    rec = _observe([1.0] + [np.nan] * 5, [True] * 6)
    k = _sector(1.0)
    assert rec.echo[0, k] and np.isclose(rec.free_m[0, k], 1.25)
    assert not rec.echo[0, _sector(46.0)]


def test_a_failed_or_silent_sensor_leaves_its_sectors_unseen() -> None:
    ok = np.array([[True, True, False, True, True, True]])
    rec = _observe([np.nan] * 6, [True] * 6, ok=ok)
    assert rec.free_m[0, _sector(46.0)] == 0.0  # sensor 3 (+45°) is not trusted
    rec = _observe([np.nan] * 6, [True, True, True, False, True, True])
    assert rec.free_m[0, _sector(-44.0)] == 0.0  # sensor 4 did not fire


def test_turning_the_heading_sees_a_blind_sector() -> None:
    k = _sector(25.0)
    assert _observe([np.nan] * 6, [True] * 6).free_m[0, k] == 0.0
    turned = _observe([np.nan] * 6, [True] * 6, heading=np.deg2rad(25.0))
    assert turned.free_m[0, k] == 4.25


def test_free_space_ages_with_motion_toward_it_and_the_unseen_speed() -> None:
    rec = _observe([np.nan] * 6, [True] * 6)
    aged = sec.age(rec, np.array([[0.5, 0.0, 0.0]]), 1.0, 0.2)
    ahead, side = _sector(1.0), _sector(91.0)
    assert np.isclose(
        aged.free_m[0, ahead], rec.free_m[0, ahead] - 0.5 * np.cos(np.deg2rad(3.75)) - 0.2
    )
    assert np.isclose(aged.free_m[0, side], rec.free_m[0, side] - 0.2, atol=0.05)
    assert aged.free_m.min() >= 0.0


def test_verified_ahead_is_bounded_by_an_unseen_sector_near_the_path() -> None:
    rec = _observe([np.nan] * 6, [True] * 6)
    forward = np.array([[1.0, 0.0]])
    # the sectors just off the forward cone are unseen: nothing is verified ahead
    assert sec.verified_ahead(rec, forward, 0.35, 3.0)[0] == 0.0
    wide = sec.SectorRecord(np.full((1, 48), 2.0), np.zeros((1, 48)), np.zeros((1, 48), bool))
    # 2 m free all round: the corridor is bounded where the sector beside the nearest leaves it
    assert np.isclose(sec.verified_ahead(wide, forward, 0.35, 3.0)[0], 2.0 * np.cos(np.pi / 24))
    assert sec.verified_ahead(wide, forward, 0.35, 1.0)[0] == 1.0


def test_world_i_does_not_depend_on_the_batch() -> None:
    rng = np.random.default_rng(3)
    ranges = np.where(rng.random((5, 6)) < 0.5, rng.uniform(0.1, 3.0, (5, 6)), np.nan)
    fired = rng.random((5, 6)) < 0.8
    heading = rng.uniform(-np.pi, np.pi, 5)
    rec = sec.observe(sec.empty_record(5, 48), 0.5, heading, ranges, fired, None, POINTING,
                      0.25, HALF_FOV, 4.0)  # fmt: skip
    for i in range(5):
        one = sec.observe(sec.empty_record(1, 48), 0.5, heading[i : i + 1], ranges[i : i + 1],
                          fired[i : i + 1], None, POINTING, 0.25, HALF_FOV, 4.0)  # fmt: skip
        assert np.array_equal(one.free_m[0], rec.free_m[i])
        assert np.array_equal(one.echo[0], rec.echo[i])
