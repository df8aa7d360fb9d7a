"""``priority_active``'s uncertainty margin: a track's disc grows with its covariance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import assert_active_ticks_agree, one_track_input, straight_planner

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import PlannerInput
from mecanav.planning.avoidance.priority import PriorityPlanner
from mecanav.planning.avoidance.priority_active_margin import MarginPlanner, uncertainty_radius

TOL = 1e-9
NO_FLOOR = {"track_error_m": 0.0, "track_error_rate_m_s": 0.0}
"""The error floor for moving tracks (on by default) off: the covariance margin alone."""


def _cov(pos_var: tuple[float, float, float], vel_var: float = 0.0) -> np.ndarray:
    """(1, 1, 4, 4) covariance with position block [[a, b], [b, c]] and velocity vel_var·I."""
    a, b, c = pos_var
    cov = np.zeros((1, 1, 4, 4))
    cov[0, 0, :2, :2] = [[a, b], [b, c]]
    cov[0, 0, 2, 2] = cov[0, 0, 3, 3] = vel_var
    return cov


def test_largest_std_is_the_larger_eigenvalue_root() -> None:
    cov = _cov((0.04, 0.01, 0.01), 0.09)
    top = np.linalg.eigvalsh(cov[0, 0, :2, :2]).max()
    assert geo.largest_std(cov, 0)[0, 0] == pytest.approx(np.sqrt(top), abs=1e-12)
    assert geo.largest_std(cov, 2)[0, 0] == pytest.approx(0.3, abs=1e-12)
    assert geo.largest_std(np.full((1, 1, 4, 4), np.nan), 0)[0, 0] == 0.0


def test_uncertainty_radius_sigma_horizon_floor_and_cap() -> None:
    cov = _cov((0.01, 0.0, 0.0), 0.0004)  # σ_p 0.1 m, σ_v 0.02 m/s
    r = uncertainty_radius(cov, 2.0, 5.0, 0.05, 1.0)  # 2 · (0.1 + 5 · 0.02 − 0.05)
    assert r[0, 0] == pytest.approx(0.3, abs=1e-12)
    assert uncertainty_radius(cov, 2.0, 5.0, 0.05, 0.2)[0, 0] == pytest.approx(0.2)
    assert uncertainty_radius(cov, 2.0, 0.0, 0.5, 1.0)[0, 0] == 0.0
    assert uncertainty_radius(np.full((1, 1, 4, 4), np.nan), 2.0, 5.0, 0.0, 1.0)[0, 0] == 0.0


def test_the_margin_planner_is_used_only_with_a_sigma() -> None:
    off = straight_planner("priority_active", **NO_FLOOR)  # off by default
    on = straight_planner("priority_active", uncertainty_sigma=2.0)
    assert type(off.inner) is PriorityPlanner
    assert isinstance(on.inner, MarginPlanner)
    assert all(isinstance(p, MarginPlanner) for p in on.detours.planners.values())


def _decide(cov: np.ndarray, kernel: str, **options: object) -> tuple[np.ndarray, int]:
    """Reference velocity and choice after 3 ticks beside one static track 0.55 m off the path
    (robot 0.25 + assumed 0.15 + clearance 0.1 = 0.5 m: just clear) with covariance cov."""
    planner = straight_planner("priority_active", kernel=kernel, **NO_FLOOR, **options)
    inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
    inp = dataclasses.replace(inp, tracks=dataclasses.replace(inp.tracks, covariance=cov))
    state = planner.init(1)
    for _ in range(3):
        state, out = planner.plan(state, inp)
    return out.reference.velocity[0], int(state.inner.choice[0])


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_an_uncertain_track_moves_the_robot_aside(kernel: str) -> None:
    sure, loose = _cov((1e-4, 0.0, 1e-4)), _cov((0.04, 0.0, 0.04))  # σ_p 0.01 m, 0.2 m
    v_off, c_off = _decide(loose, kernel, uncertainty_sigma=0.0)
    v_sure, c_sure = _decide(sure, kernel, uncertainty_sigma=1.0, uncertainty_horizon_s=0.0)
    v_loose, c_loose = _decide(loose, kernel, uncertainty_sigma=1.0, uncertainty_horizon_s=0.0)
    v_moving, c_moving = _decide(loose, kernel, uncertainty_sigma=1.0, uncertainty_tracks="moving")
    v_split, c_split = _decide(loose, kernel, uncertainty_sigma=1.0, uncertainty_tracks="split")
    # off, or a well-known track (0.01 m of margin): straight on, as without the option
    assert v_off[1] == 0.0 and c_sure == c_off and v_sure[1] == 0.0
    # σ_p 0.2 m: the disc reaches the path's safety band, the robot moves away from it
    assert c_loose != c_off and v_loose[1] < -0.01
    # "moving": the standing track is not widened; "split": by its position's σ alone
    assert c_moving == c_off and v_moving[1] == 0.0
    assert c_split == c_loose and v_split[1] < -0.01


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_split_widens_a_standing_track_by_its_position_only(kernel: str) -> None:
    """σ_p 0.01 m, σ_v 0.3 m/s on a standing track: "all" counts 1 s of the velocity's σ
    (0.31 m of margin) and moves aside, "split" only σ_p (0.02 m) and goes straight on."""
    cov = _cov((1e-4, 0.0, 1e-4), 0.09)
    _, c_off = _decide(cov, kernel, uncertainty_sigma=0.0)
    on = {"uncertainty_sigma": 2.0, "uncertainty_max_m": 0.5}
    v_all, c_all = _decide(cov, kernel, uncertainty_tracks="all", **on)
    v_split, c_split = _decide(cov, kernel, uncertainty_tracks="split", **on)
    assert c_all != c_off and v_all[1] < -0.01
    assert c_split == c_off and v_split[1] == 0.0


def test_split_margin_of_moving_and_standing_tracks() -> None:
    """The margin itself (sigma 2, horizon 1 s, "split", k 4): a moving track (speed 0.3 m/s ≥
    4 σ_v = 0.2 m/s) takes σ_p + 1 s · σ_v, a standing one (speed 0) and a doubtful one
    (0.15 m/s < 4 σ_v) σ_p alone."""
    planner = straight_planner(
        "priority_active", uncertainty_sigma=2.0, uncertainty_tracks="split",
        uncertainty_moving_k=4.0, **NO_FLOOR,
    )  # fmt: skip
    inp = one_track_input(planner.inner, (3.9, 0.55), 2.0)
    tracks = inp.tracks
    base = planner.inner.extra_radius(tracks)
    cov = _cov((0.0025, 0.0, 0.0025), 0.0025)  # σ_p 0.05 m, σ_v 0.05 m/s
    for speed, want in [(0.3, 2.0 * (0.05 + 0.05)), (0.0, 2.0 * 0.05), (0.15, 2.0 * 0.05)]:
        vel = np.zeros_like(tracks.velocity_m_s)
        vel[0, 0, 0] = speed
        moved = dataclasses.replace(tracks, covariance=cov, velocity_m_s=vel)
        got = planner.inner.extra_radius(moved) - base
        assert got[0, 0] == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("tracks", ["all", "split"])
def test_compiled_and_numpy_ticks_agree_with_the_margin(tracks: str) -> None:
    """Over the check problem, with covariances that change every tick while the radius column
    stays the same object, the kernel equals the reference (no stale cached margin)."""
    rng = np.random.default_rng(3)
    opts = {"uncertainty_sigma": 1.5, "uncertainty_horizon_s": 1.0, "uncertainty_max_m": 0.4,
            "uncertainty_tracks": tracks, **NO_FLOOR}  # fmt: skip
    radius: list[np.ndarray] = []  # one read-only column for every tick (made at the first)

    def modify(inp: PlannerInput) -> PlannerInput:
        shape = inp.tracks.track_id.shape
        if not radius:
            radius.append(np.full(shape, 0.15))
            radius[0].flags.writeable = False
        cov = np.zeros((*shape, 4, 4))
        var = rng.uniform(0.0, 0.05, shape)
        cov[..., 0, 0] = cov[..., 1, 1] = var
        tracks = dataclasses.replace(inp.tracks, covariance=cov, radius_m=radius[0])
        return dataclasses.replace(inp, tracks=tracks)

    assert_active_ticks_agree(opts, modify, TOL)


@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("uncertainty_sigma", -0.1),
        ("uncertainty_sigma", 10.5),
        ("uncertainty_horizon_s", -1.0),
        ("uncertainty_horizon_s", 61.0),
        ("uncertainty_floor_m", -0.01),
        ("uncertainty_max_m", -0.01),
        ("uncertainty_max_m", 10.5),
        ("uncertainty_moving_k", -0.5),
        ("uncertainty_standing_horizon_s", -1.0),
    ],
)
def test_uncertainty_options_out_of_range_are_refused(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=field):
        ActiveOptions(**{field: bad})


def test_uncertainty_options_at_their_bounds_are_taken() -> None:
    o = ActiveOptions(
        uncertainty_sigma=10.0, uncertainty_horizon_s=60.0, uncertainty_floor_m=10.0,
        uncertainty_max_m=0.0,
    )  # fmt: skip
    assert o.uncertainty_sigma == 10.0 and o.uncertainty_max_m == 0.0
    default = ActiveOptions()  # off by default
    assert (default.uncertainty_sigma, default.uncertainty_horizon_s) == (0.0, 1.0)
    assert (default.uncertainty_tracks, default.uncertainty_moving_k) == ("all", 2.0)
    assert default.uncertainty_standing_horizon_s == 0.0
    assert (default.uncertainty_floor_m, default.uncertainty_max_m) == (0.0, 0.3)
    with pytest.raises(ValueError, match="uncertainty_tracks"):
        ActiveOptions(uncertainty_tracks="standing")
