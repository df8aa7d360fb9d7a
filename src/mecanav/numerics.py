"""How floating-point errors (overflow, invalid operations, division by zero) are treated.

The simulation loop runs under ``np.errstate(**float_errors())``. By default the errors are
silent: a user never sees a numpy warning, and the simulator reports a state that stops being
finite as a divergence of its own. With the environment variable ``MECANAV_FLOAT_ERRORS=raise``
(the test suite sets it) every such error raises ``FloatingPointError`` where it happens, so a
NaN cannot propagate silently; ``warn`` restores numpy's warnings.

It also holds the tick loop's cheap helpers: :func:`is_scalar`, the test for one time serving
every world, and :func:`row_broadcast`, one row seen as N identical rows.
"""

from __future__ import annotations

import os

import numpy as np

FLOAT_ERRORS_ENV = "MECANAV_FLOAT_ERRORS"
"""Environment variable choosing the mode: "ignore" (default), "warn" or "raise"."""
MODES = ("ignore", "warn", "raise")


def float_mode() -> str:
    """The mode from the environment ("ignore" when unset or not one of MODES)."""
    mode = os.environ.get(FLOAT_ERRORS_ENV, "ignore").strip().lower()
    return mode if mode in MODES else "ignore"


def float_errors() -> dict[str, str]:
    """``np.errstate`` keyword arguments of the current mode (underflow is always ignored)."""
    mode = float_mode()
    return {"divide": mode, "over": mode, "invalid": mode, "under": "ignore"}


def is_scalar(x: object) -> bool:
    """``np.ndim(x) == 0``, answered without numpy for a Python float (one time per tick)."""
    return type(x) is float or np.ndim(x) == 0


def row_broadcast(row: np.ndarray, n: int) -> np.ndarray:
    """``np.broadcast_to(row, (n, *row.shape))``, read-only; for n = 1 a plain view of ``row``
    with a leading axis, which costs a tenth of a broadcast (the same values either way)."""
    if n != 1:
        return np.broadcast_to(row, (n, *row.shape))
    view = row[None]
    view.flags.writeable = False
    return view
