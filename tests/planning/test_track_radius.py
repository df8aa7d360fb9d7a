"""``priority_active`` keeps each track's reported radius clear; the faithful variants do not."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import assert_active_ticks_agree, one_track_input, straight_planner

from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import PlannerInput

TOL = 1e-9


def _plan(method: str, radius: float | None, **options: object) -> tuple[np.ndarray, int]:
    """Reference velocity and choice after 3 ticks beside one static track 0.55 m off the path
    (centre distance 0.55 m: clear of robot 0.25 + 0.15 + clearance 0.1, not of a 0.3 m disc)."""
    planner = straight_planner(method, **options)
    inner = getattr(planner, "inner", planner)
    inp = one_track_input(inner, (3.9, 0.55), 2.0)
    if radius is not None:
        tracks = dataclasses.replace(inp.tracks, radius_m=np.array([[radius]]))
        inp = dataclasses.replace(inp, tracks=tracks)
    state = planner.init(1)
    for _ in range(3):
        state, out = planner.plan(state, inp)
    inner_state = getattr(state, "inner", state)
    return out.reference.velocity[0], int(inner_state.choice[0])


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_a_reported_large_radius_moves_priority_active_aside(kernel: str) -> None:
    v_none, c_none = _plan("priority_active", None, kernel=kernel)
    v_small, c_small = _plan("priority_active", 0.15, kernel=kernel)
    v_big, c_big = _plan("priority_active", 0.3, kernel=kernel)
    # no radius, or the assumed one: the same decision, straight on
    np.testing.assert_array_equal(v_none, v_small)
    assert c_none == c_small and v_small[1] == 0.0
    # a 0.3 m disc there: straight on is no longer clear, the robot moves away from it
    assert c_big != c_small and v_big[1] < -0.01


@pytest.mark.parametrize("method", ["priority", "priority_predictive"])
def test_the_faithful_variants_keep_the_assumed_radius(method: str) -> None:
    v_big, c_big = _plan(method, 0.3)
    v_none, c_none = _plan(method, None)
    np.testing.assert_array_equal(v_big, v_none)
    assert c_big == c_none


def test_track_radius_assumed_ignores_the_reported_radius() -> None:
    v_big, c_big = _plan("priority_active", 0.3, track_radius="assumed")
    v_none, c_none = _plan("priority_active", None)
    np.testing.assert_array_equal(v_big, v_none)
    assert c_big == c_none


def test_compiled_and_numpy_ticks_agree_with_reported_radii() -> None:
    """The check problem's tracks with radii of 0.1-0.45 m: the kernel equals the reference."""
    rng = np.random.default_rng(7)

    def modify(inp: PlannerInput) -> PlannerInput:
        radius = np.where(
            inp.tracks.valid, rng.uniform(0.1, 0.45, inp.tracks.track_id.shape), np.nan
        )
        return dataclasses.replace(inp, tracks=dataclasses.replace(inp.tracks, radius_m=radius))

    assert_active_ticks_agree({}, modify, TOL)


def test_track_radius_is_checked() -> None:
    with pytest.raises(ValueError, match="track_radius"):
        ActiveOptions(track_radius="measured")
