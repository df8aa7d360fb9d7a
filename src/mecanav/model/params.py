"""Physical parameters of the four-Mecanum-wheeled robot.

The paper gives no numeric parameters besides the body radius; the defaults below come from
published robots and datasheets where a source exists, and are marked *assumed* otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from mecanav.bounds import bounded, check_bounds


@dataclass(frozen=True)
class RobotParams:
    """Robot geometry, inertia, friction and actuator limits, all SI.

    Wheel order everywhere is FL, FR, RL, RR (front-left, front-right, rear-left, rear-right);
    rollers at 45 degrees.
    """

    radius_m: float = bounded(0.25, "[0.01, 10]", "m")
    """Body radius used for clearance and collisions [m] (the paper)."""
    wheel_radius_m: float = bounded(0.05, "[0.001, 1]", "m")
    """Wheel radius r [m] (ROSbot XL and Nexus 4WD models)."""
    half_wheelbase_m: float = bounded(0.15, "[0.001, 10]", "m")
    """a: half the distance between front and rear axles [m] (Nexus 4WD wheel centres)."""
    half_track_m: float = bounded(0.15, "[0.001, 10]", "m")
    """b: half the distance between left and right wheels [m] (Nexus 4WD wheel centres)."""
    platform_mass_kg: float = bounded(10.0, "[0.01, 10000]", "kg")
    """m_p: platform mass without wheels [kg] (*assumed*; youBot base 22 kg, Nexus 2 kg)."""
    platform_inertia_kg_m2: float = bounded(0.3125, "[0.0001, 10000]", "kg m^2")
    """I_p: platform yaw inertia about its centre of mass [kg m^2] (*assumed* cylinder ½ m_p R²)."""
    wheel_mass_kg: float = bounded(0.4, "[0, 1000]", "kg")
    """m_w: mass of one wheel [kg] (youBot URDF wheel)."""
    wheel_spin_inertia_kg_m2: float = bounded(5e-4, "[0, 100]", "kg m^2")
    """I_w: one wheel's inertia about its axle [kg m^2] (*assumed* disc ½ m_w r²)."""
    wheel_yaw_inertia_kg_m2: float = bounded(2.5e-4, "[0, 100]", "kg m^2")
    """I_wz: one wheel's inertia about the vertical [kg m^2] (*assumed* disc ¼ m_w r²)."""
    com_offset_x_m: float = bounded(0.0, "[-10, 10]", "m")
    """h_x: centre-of-mass offset from the geometric centre, body x [m]."""
    com_offset_y_m: float = bounded(0.0, "[-10, 10]", "m")
    """h_y: centre-of-mass offset from the geometric centre, body y [m]."""
    max_wheel_torque_nm: float = bounded(2.0, "[0.001, 10000]", "N m")
    """Stall torque of one wheel motor [N m] (Pololu 37D 50:1 gearmotor, about 2.06 N m)."""
    max_wheel_speed_rad_s: float = bounded(20.0, "[0.01, 1000000]", "rad/s")
    """No-load speed of one wheel motor [rad/s] (Pololu 50:1, about 200 rpm = 21 rad/s)."""
    viscous_friction_nm_s: float = bounded(0.005, "[0, 1000]", "N m s/rad")
    """b_v: viscous friction at each wheel [N m s/rad] (*assumed*, no sourced value)."""
    coulomb_friction_nm: float = bounded(0.03, "[0, 1000]", "N m")
    """tau_c: Coulomb friction at each wheel [N m] (*assumed*, no sourced value)."""
    coulomb_smoothing_rad_s: float = bounded(0.1, "[1e-06, 1000]", "rad/s")
    """epsilon: wheel speed over which tanh smooths the Coulomb sign [rad/s]."""

    def __post_init__(self) -> None:
        positive = (
            "radius_m",
            "wheel_radius_m",
            "half_wheelbase_m",
            "half_track_m",
            "platform_mass_kg",
            "platform_inertia_kg_m2",
            "max_wheel_torque_nm",
            "max_wheel_speed_rad_s",
            "coulomb_smoothing_rad_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0 (got {value})")
        for name in (
            "wheel_mass_kg",
            "wheel_spin_inertia_kg_m2",
            "wheel_yaw_inertia_kg_m2",
            "viscous_friction_nm_s",
            "coulomb_friction_nm",
        ):
            value = getattr(self, name)
            if value < 0:
                raise ValueError(f"{name}: must be >= 0 (got {value})")
        check_bounds(self)

    @property
    def lever_m(self) -> float:
        """L = a + b, the kinematic lever of the yaw rate [m]."""
        return self.half_wheelbase_m + self.half_track_m

    @property
    def mass_bar_kg(self) -> float:
        """m̄ = m_p + 4 m_w + 4 I_w / r², the translational inertia [kg]."""
        r = self.wheel_radius_m
        return (
            self.platform_mass_kg
            + 4 * self.wheel_mass_kg
            + 4 * self.wheel_spin_inertia_kg_m2 / r**2
        )

    @property
    def inertia_bar_kg_m2(self) -> float:
        """Ī, the yaw inertia about the geometric centre including the wheels [kg m^2]."""
        r, L = self.wheel_radius_m, self.lever_m
        a, b = self.half_wheelbase_m, self.half_track_m
        h2 = self.com_offset_x_m**2 + self.com_offset_y_m**2
        return (
            self.platform_inertia_kg_m2
            + self.platform_mass_kg * h2
            + 4 * self.wheel_yaw_inertia_kg_m2
            + 4 * self.wheel_mass_kg * (a**2 + b**2)
            + 4 * self.wheel_spin_inertia_kg_m2 * L**2 / r**2
        )

    @property
    def max_speed_m_s(self) -> float:
        """Top straight-line speed the wheel speed limit allows [m/s]."""
        return self.max_wheel_speed_rad_s * self.wheel_radius_m

    def with_updates(self, **changes: float) -> RobotParams:
        """Return a copy with some fields changed (validated)."""
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of all configurable fields."""
        return tuple(f.name for f in fields(cls))


def as_batch(x: np.ndarray, width: int) -> np.ndarray:
    """View ``x`` as a float array of shape (N, width), promoting a single row to N = 1."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"expected shape (N, {width}), got {np.shape(x)}")
    return arr
