"""``priority_active``'s uncertainty margin and error floor on ``multi`` episodes (obstacles no
faster than the robot, kalman) that made contact without them."""

from __future__ import annotations

import numpy as np
from test_active_clutter import BEFORE_LOOKS, _clearance, _episodes

NO_FLOOR = {"track_error_m": 0.0, "track_error_rate_m_s": 0.0, **BEFORE_LOOKS}
"""``priority_active`` without its error floor for moving tracks (on by default), and without
items 16 and 17 (as when these episodes were read)."""
NO_MARGIN = {"uncertainty_sigma": 0.0, **NO_FLOOR}
"""``priority_active`` without its uncertainty margin (and without the error floor)."""
MARGIN = {
    "uncertainty_sigma": 2.0, "uncertainty_horizon_s": 1.0, "uncertainty_tracks": "split",
    "uncertainty_moving_k": 4.0, **NO_FLOOR,
}  # fmt: skip
"""The margin measured on the tuning seeds (docs/methods/priority_active.md): moving tracks by
σ_p + 1 s · σ_v, the others by σ_p, twice."""


def _multi(cases: list[tuple[int, int]], options: dict) -> tuple:
    """``multi`` episodes (benchmark seed, index), obstacles at 0.1-0.28 m/s, run as one batch."""
    return _episodes("multi", {"speed_m_s": [0.1, 0.28]}, cases, options)


def test_multi_cases_with_contact_pass_clear_with_the_margin() -> None:
    # seed 100 episodes 31, 34 and 59: a slow disc's track coasts or carries a wrong velocity
    # near the robot, which passes into the disc without the margin
    cases = [(100, 31), (100, 34), (100, 59)]
    rec_off, scenarios = _multi(cases, NO_MARGIN)
    off = _clearance(rec_off, scenarios)
    assert (off < 0.0).all()  # every one in contact
    rec_on, scenarios = _multi(cases, MARGIN)
    on = _clearance(rec_on, scenarios)
    assert rec_on.reached_goal.all()
    assert (on >= 0.10).all()  # 0.109, 0.240 and 0.216 m measured
    assert np.all(on > off + 0.3)


def test_multi_cases_with_contact_pass_clear_with_the_error_floor() -> None:
    # seed 100 episodes 31 and 34 (above): the error floor's defaults (0.1 m on a surely moving
    # track, plus 0.1 m per second without an echo) take both from contact to clear
    cases = [(100, 31), (100, 34)]
    rec_off, scenarios = _multi(cases, NO_FLOOR)
    off = _clearance(rec_off, scenarios)
    assert (off < 0.0).all()
    rec_on, scenarios = _multi(cases, BEFORE_LOOKS)
    on = _clearance(rec_on, scenarios)
    assert rec_on.reached_goal.all()
    assert (on >= 0.10).all()  # 0.174 and 0.108 m measured
