"""Small benchmark settings for the tests: 1 m paths and a 0.05 s clock, four episodes."""

from __future__ import annotations

TINY_SET = ["family.length_m=1.0", "simulation.dt_s=0.05", "simulation.control_period_s=0.05"]
"""--set items that make an episode cost a fraction of a second."""
TINY_ARGS = [
    "--families", "head_on", "--methods", "none,priority", "--perception", "kalman",
    "--runs", "2", "--seed", "3",
    *(a for item in TINY_SET for a in ("--set", item)),
]  # fmt: skip
"""The command-line flags of the tests' benchmark: 4 episodes."""
