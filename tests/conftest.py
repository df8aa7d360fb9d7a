"""Shared fixtures."""

from __future__ import annotations

import pytest

from mecanav.model.params import RobotParams


@pytest.fixture
def params() -> RobotParams:
    """Default robot parameters."""
    return RobotParams()


@pytest.fixture
def offset_params() -> RobotParams:
    """Parameters with a centre-of-mass offset, so M depends on theta and C is non-zero."""
    return RobotParams(com_offset_x_m=0.03, com_offset_y_m=-0.02)
