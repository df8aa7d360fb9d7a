"""Shared fixtures.

Floating-point errors raise inside the simulation loop and every CLI subprocess
(``MECANAV_FLOAT_ERRORS=raise``, see :mod:`mecanav.numerics`), so that a NaN or an overflow
fails the test where it happens instead of propagating silently.
"""

from __future__ import annotations

import os

import pytest

from mecanav.model.params import RobotParams
from mecanav.numerics import FLOAT_ERRORS_ENV

os.environ.setdefault(FLOAT_ERRORS_ENV, "raise")


@pytest.fixture
def params() -> RobotParams:
    """Default robot parameters."""
    return RobotParams()


@pytest.fixture
def offset_params() -> RobotParams:
    """Parameters with a centre-of-mass offset, so M depends on theta and C is non-zero."""
    return RobotParams(com_offset_x_m=0.03, com_offset_y_m=-0.02)
