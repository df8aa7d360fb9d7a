"""mecanav.numerics: the tick loop's shape test agrees with ``np.ndim(x) == 0``, and one row
seen as N rows equals a broadcast."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.numerics import is_scalar, row_broadcast


@pytest.mark.parametrize(
    "x",
    [0.5, float("nan"), 3, np.float64(0.25), np.array(1.5), np.zeros(1), np.zeros((2, 1)), [0.1]],
)
def test_is_scalar_agrees_with_ndim(x: object) -> None:
    assert is_scalar(x) == (np.ndim(x) == 0)


@pytest.mark.parametrize("n", [1, 2, 5])
@pytest.mark.parametrize("row", [np.array([True, False, True]), np.arange(4.0), np.zeros((3, 2))])
def test_row_broadcast_equals_broadcast_to(n: int, row: np.ndarray) -> None:
    out = row_broadcast(row, n)
    expected = np.broadcast_to(row, (n, *row.shape))
    assert out.shape == expected.shape and out.dtype == row.dtype
    assert np.array_equal(out, expected)
    assert not out.flags.writeable
    assert np.shares_memory(out, row)  # a view, no copy
    assert row.flags.writeable  # the row itself stays as it was
