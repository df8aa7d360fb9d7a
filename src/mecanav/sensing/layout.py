"""Where the sensors of a range-sensor array sit on the robot and where they point.

Body frame X forward, Y left, angles CCW. Shapes: N robots, S sensors.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from mecanav.model.kinematics import wrap_angle


@dataclass(frozen=True)
class SonarLayout:
    """Where the sensors sit on the body and where they point.

    Attributes:
        mount_angle_rad: Body-frame bearing of each sensor's mount point from the centre.
        pointing_angle_rad: Body-frame heading of each sensor's axis.
        mount_radius_m: Distance of the mount points from the body centre [m].
    """

    mount_angle_rad: tuple[float, ...]
    pointing_angle_rad: tuple[float, ...]
    mount_radius_m: float = 0.25

    def __post_init__(self) -> None:
        if len(self.mount_angle_rad) == 0:
            raise ValueError(
                f"mount_angle_rad: needs at least one sensor (got {self.mount_angle_rad!r})"
            )
        if len(self.pointing_angle_rad) != len(self.mount_angle_rad):
            raise ValueError(
                "pointing_angle_rad: needs one angle per mount angle "
                f"(got {len(self.pointing_angle_rad)} for {len(self.mount_angle_rad)})"
            )
        if not (math.isfinite(self.mount_radius_m) and self.mount_radius_m >= 0):
            raise ValueError(
                f"mount_radius_m: must be finite and >= 0 (got {self.mount_radius_m!r})"
            )

    @property
    def n_sensors(self) -> int:
        """S, the number of sensors."""
        return len(self.mount_angle_rad)

    @classmethod
    def from_degrees(
        cls, pairs: Iterable[tuple[float, float]], mount_radius_m: float = 0.25
    ) -> SonarLayout:
        """Layout from (mount angle, pointing angle) pairs in degrees, one pair per sensor."""
        pairs = list(pairs)
        return cls(
            mount_angle_rad=tuple(math.radians(m) for m, _ in pairs),
            pointing_angle_rad=tuple(math.radians(p) for _, p in pairs),
            mount_radius_m=mount_radius_m,
        )

    @classmethod
    def paper(cls) -> SonarLayout:
        """The paper's six sensors (Section 4), on the body radius R = 0.25 m.

        Sensors 1 and 2 face forward, mounted at +10 and -10 degrees; sensors 3 and 4 at +45 and
        -45 degrees; sensors 5 and 6 at +90 and -90 degrees, each pointing along its mount angle.
        The +-10 degree mount angles are ours: the paper only says "two in front".
        """
        return cls.from_degrees([(10, 0), (-10, 0), (45, 45), (-45, -45), (90, 90), (-90, -90)])


def sensor_poses(layout: SonarLayout, robot_pose: np.ndarray) -> np.ndarray:
    """World poses of the sensors of N robots.

    Args:
        layout: Sensor mounting on the body.
        robot_pose: Robot poses (x, y, theta) in the world, (N, 3).

    Returns:
        (N, S, 3) sensor (x, y, axis heading), headings wrapped to (-pi, pi].
    """
    theta = robot_pose[:, 2:3]
    mount = theta + np.asarray(layout.mount_angle_rad)
    r = layout.mount_radius_m
    x = robot_pose[:, 0:1] + r * np.cos(mount)
    y = robot_pose[:, 1:2] + r * np.sin(mount)
    heading = wrap_angle(theta + np.asarray(layout.pointing_angle_rad))
    return np.stack([x, y, heading], axis=-1)
