"""``priority_active``'s uncertainty margin on ``multi`` episodes (obstacles no faster than the
robot, kalman) that made contact without it."""

from __future__ import annotations

import numpy as np
from test_active_clutter import _clearance, _episodes

NO_MARGIN = {"uncertainty_sigma": 0.0}
"""``priority_active`` without its uncertainty margin."""
MARGIN = {
    "uncertainty_sigma": 2.0, "uncertainty_horizon_s": 1.0, "uncertainty_tracks": "split",
    "uncertainty_moving_k": 4.0,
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
