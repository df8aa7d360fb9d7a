"""The observation and action spaces of the environments (units in docs/gym.md)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from mecanav.gym.core import Worlds
from mecanav.planning.avoidance.policy import POSITION_LIMIT_M, SPEED_LIMIT, action_limits


def observation_space(worlds: Worlds) -> spaces.Dict:
    """The Dict space of one world's observation."""
    sonar = worlds.template.sonar
    n_sensors = sonar.layout.n_sensors if sonar.enabled else 0
    range_max = np.float32(sonar.range_max_m if sonar.enabled else 0.0)
    pos = {"low": -POSITION_LIMIT_M, "high": POSITION_LIMIT_M, "dtype": np.float32}
    vel = {"low": -SPEED_LIMIT, "high": SPEED_LIMIT, "dtype": np.float32}
    entries: dict[str, spaces.Space] = {
        "sonar_m": spaces.Box(0.0, range_max, (n_sensors,), np.float32),
        "sonar_valid": spaces.MultiBinary(n_sensors),
        "goal_m": spaces.Box(shape=(2,), **pos),
        "carrot_m": spaces.Box(shape=(2,), **pos),
        "twist": spaces.Box(shape=(3,), **vel),
    }
    if worlds.slots:
        low = np.tile(
            np.float32([-POSITION_LIMIT_M] * 2 + [-SPEED_LIMIT] * 2 + [0.0]), (worlds.slots, 1)
        )
        high = np.tile(
            np.float32([POSITION_LIMIT_M] * 2 + [SPEED_LIMIT] * 2 + [POSITION_LIMIT_M]),
            (worlds.slots, 1),
        )
        entries["obstacles"] = spaces.Box(low, high, dtype=np.float32)
        entries["obstacles_mask"] = spaces.MultiBinary(worlds.slots)
    return spaces.Dict(entries)


def action_space(worlds: Worlds) -> spaces.Box:
    """Body-frame (vx, vy, yaw rate), or the four wheel torques with action_type = "torque"."""
    if worlds.action_type == "torque":
        limit = np.float32(worlds.params.max_wheel_torque_nm)
        return spaces.Box(-limit, limit, (4,), np.float32)
    limit = action_limits(worlds.command).astype(np.float32)
    return spaces.Box(-limit, limit, (3,), np.float32)
