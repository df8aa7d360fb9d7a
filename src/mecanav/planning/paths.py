"""The paper's reference paths and a registry of named path shapes.

The paper's figures are not in its text; it says the path is "question-mark shaped" with 90°
corners and gives the desired lengths and durations (docs/paper_targets.md): 10.267 m in 37.17 s for
Example 1 and 10.98 m in 38.88 s for Example 2. The shapes below are ours: up the left side,
across the top, down the right side, back to the middle and down the stem, five straight
segments joined by 90° corners, with exactly those lengths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NamedPath:
    """A path shape with the duration the paper's robot took to follow it."""

    points_m: tuple[tuple[float, float], ...]
    duration_s: float
    """Desired time from start to goal [s]."""

    @property
    def length_m(self) -> float:
        """Polyline length [m]."""
        pts = np.asarray(self.points_m)
        return float(np.hypot(*np.diff(pts, axis=0).T).sum())

    def speed_for(self, blend_s: float) -> float:
        """Nominal speed [m/s] that makes a blended reference last ``duration_s``."""
        return self.length_m / (self.duration_s - blend_s)


QUESTION_MARK_1 = NamedPath(
    points_m=((0.0, 0.0), (0.0, 2.0), (3.0, 2.0), (3.0, -0.2), (1.0, -0.2), (1.0, -1.267)),
    duration_s=37.17,
)
"""Example 1's path: 2.0 + 3.0 + 2.2 + 2.0 + 1.067 = 10.267 m. Its sides are 2 m apart so that
an obstacle crossing the top and the middle bar between them stays clear of the sides."""

QUESTION_MARK_2 = NamedPath(
    points_m=((0.0, 0.0), (0.0, 2.4), (2.6, 2.4), (2.6, 0.0), (1.4, 0.0), (1.4, -2.38)),
    duration_s=38.88,
)
"""Example 2's path: 2.4 + 2.6 + 2.4 + 1.2 + 2.38 = 10.98 m."""

NAMED_PATHS: dict[str, NamedPath] = {
    "question_mark_1": QUESTION_MARK_1,
    "question_mark_2": QUESTION_MARK_2,
}
