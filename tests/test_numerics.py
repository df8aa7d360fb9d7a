"""mecanav.numerics.is_scalar: the tick loop's shape test agrees with ``np.ndim(x) == 0``."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.numerics import is_scalar


@pytest.mark.parametrize(
    "x",
    [0.5, float("nan"), 3, np.float64(0.25), np.array(1.5), np.zeros(1), np.zeros((2, 1)), [0.1]],
)
def test_is_scalar_agrees_with_ndim(x: object) -> None:
    assert is_scalar(x) == (np.ndim(x) == 0)
