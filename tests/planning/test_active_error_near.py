"""``priority_active``'s error floor by where a track lies: faded with its distance from the robot
(with the covariance margin), raised behind the cones."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import one_track_input, straight_planner

from mecanav.planning.avoidance.active_options import ActiveOptions

GAP_M = float(np.hypot(0.9, 0.55)) - 0.25 - 0.15
"""The track's disc's distance from the robot's rim (assumed radius) [m], about 0.655 m."""
SURE = np.diag([1e-4, 1e-4, 1e-4, 1e-4])[None, None]
"""(1, 1, 4, 4) a covariance that says the track is known to 1 cm and 1 cm/s."""


def _table(planner: object, t_s: float, since_s: float, cov: np.ndarray = SURE) -> object:
    """One track at (3.9, 0.55) moving along -x at 0.15 m/s, its echo ``since_s`` before
    ``t_s``: 0.9 m ahead of a robot at (3, 0), its disc 0.655 m from the rim (1.055 m
    between the centres, robot 0.25 m, assumed radius 0.15 m)."""
    tracks = one_track_input(planner.inner, (3.9, 0.55), 2.0).tracks
    vel = np.zeros_like(tracks.velocity_m_s)
    vel[0, 0, 0] = -0.15
    return dataclasses.replace(
        tracks, velocity_m_s=vel, covariance=cov, last_seen_s=np.array([[t_s - since_s]])
    )


@pytest.mark.parametrize(
    ("near_m", "share"), [(0.0, 1.0), (1.0, 1.0), (0.5, 2.0 - GAP_M / 0.5), (0.3, 0.0)]
)
def test_the_floor_fades_with_the_tracks_distance_from_the_rim(near_m: float, share: float):
    planner = straight_planner("priority_active", track_error_near_m=near_m)
    tracks = _table(planner, 5.0, 1.0)  # 0.1 m + 1 s × 0.1 m/s = 0.2 m of floor
    planner.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, 0.0]]))
    assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.2 * share)
    # the robot beside the track: the floor in full
    planner.inner.at(5.0, None, None, None, np.array([[3.9, 0.0, 0.0]]))
    assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.2)


def test_the_covariance_margin_fades_too_and_the_reported_radius_does_not() -> None:
    cov = np.diag([0.0025, 0.0025, 1e-4, 1e-4])[None, None]  # σ_p 5 cm
    opts = {"uncertainty_sigma": 2.0, "uncertainty_horizon_s": 0.0, "track_error_m": 0.0}
    full = straight_planner("priority_active", **opts)
    faded = straight_planner("priority_active", track_error_near_m=0.3, **opts)
    tracks = dataclasses.replace(_table(full, 5.0, 0.0, cov), radius_m=np.array([[0.25]]))
    for p in (full, faded):
        p.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, 0.0]]))
    # 0.1 m of reported radius above the assumed 0.15 m, and 2 σ = 0.1 m of margin; the disc
    # 0.555 m from the rim is beyond 2 × 0.3 m only by the reported radius's 0.1 m
    assert full.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.2)
    assert faded.inner.extra_radius(tracks)[0, 0] == pytest.approx(
        0.1 + 0.1 * (2 - (GAP_M - 0.1) / 0.3)
    )


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_a_far_stale_track_moves_the_robot_aside_only_without_the_fade(kernel: str) -> None:
    """2 s without an echo: 0.3 m of floor, the disc reaches the robot's band (0.55 m off the
    path against 0.5 m) and the robot moves away from it; faded at 0.3 m, the disc 0.655 m
    from the rim gets none and the robot goes straight on."""
    lateral = {}
    for near_m in (0.0, 0.3):
        planner = straight_planner("priority_active", kernel=kernel, track_error_near_m=near_m)
        inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
        state = planner.init(1)
        for _ in range(3):
            tracks = _table(planner, inp.t_s, 2.0)
            state, out = planner.plan(state, dataclasses.replace(inp, tracks=tracks))
        lateral[near_m] = float(out.reference.velocity[0, 1])
    assert lateral[0.0] < -0.01
    assert lateral[0.3] == 0.0


def test_a_track_behind_the_cones_gets_a_higher_floor() -> None:
    planner = straight_planner("priority_active", track_error_behind_m=0.15)
    tracks = _table(planner, 5.0, 0.0)  # an echo this tick: 0.1 m of floor
    ahead = np.array([[3.0, 0.0, 0.0]])  # the track at +31° of the heading
    planner.inner.at(5.0, None, None, None, ahead)
    assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.1)
    for heading in (np.pi, -1.0):  # the track at -149° (behind) and at +88° (not)
        planner.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, heading]]))
        bearing = np.degrees(abs(np.arctan2(0.55, 0.9) - heading)) % 360.0
        behind = min(bearing, 360.0 - bearing) > 97.5
        assert behind == (heading == np.pi)
        want = 0.25 if behind else 0.1
        assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(want)
    # the raise is capped with the rest of the floor; off by default
    capped = straight_planner("priority_active", track_error_behind_m=0.5)
    capped.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, np.pi]]))
    assert capped.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.3)
    off = straight_planner("priority_active")
    off.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, np.pi]]))
    assert off.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.1)


def test_the_covariance_margin_only_behind_the_cones() -> None:
    """``uncertainty_behind``: a track known to 5 cm gets 4 σ = 0.2 m of margin (plus the
    floor's 0.1 m) behind the robot, and the floor alone ahead of it."""
    cov = np.diag([0.0025, 0.0025, 1e-4, 1e-4])[None, None]
    opts = {"uncertainty_sigma": 4.0, "uncertainty_horizon_s": 0.0, "uncertainty_tracks": "all"}
    planner = straight_planner("priority_active", uncertainty_behind=True, **opts)
    everywhere = straight_planner("priority_active", **opts)
    tracks = _table(planner, 5.0, 0.0, cov)
    for heading, want in ((0.0, 0.1), (np.pi, 0.3)):
        for p in (planner, everywhere):
            p.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, heading]]))
        assert planner.inner.extra_radius(tracks)[0, 0] == pytest.approx(want)
        assert everywhere.inner.extra_radius(tracks)[0, 0] == pytest.approx(0.3)
    # nor, as the floor, at a standing disc's place
    planner.inner.at(5.0, None, np.array([[True]]), None, np.array([[3.0, 0.0, np.pi]]))
    assert planner.inner.extra_radius(tracks)[0, 0] == 0.0
    # with the floor off too, the margin stays behind (the floor's planner, adding none)
    alone = straight_planner(
        "priority_active", uncertainty_behind=True, track_error_m=0.0, track_error_rate_m_s=0.0,
        **opts,
    )  # fmt: skip
    for heading, want in ((0.0, 0.0), (np.pi, 0.2)):
        alone.inner.at(5.0, None, None, None, np.array([[3.0, 0.0, heading]]))
        assert alone.inner.extra_radius(tracks)[0, 0] == pytest.approx(want)


def test_track_error_near_and_behind_defaults_and_ranges() -> None:
    o = ActiveOptions()
    assert o.track_error_near_m == 0.0 and o.track_error_behind_m == 0.0  # off by default
    assert o.track_error_behind_deg == 97.5 and not o.uncertainty_behind
    for field, bad in [
        ("track_error_near_m", -0.1), ("track_error_near_m", 10.5),
        ("track_error_behind_m", -0.1), ("track_error_behind_deg", 181.0),
    ]:  # fmt: skip
        with pytest.raises(ValueError, match=field):
            ActiveOptions(**{field: bad})
