"""The ``faults`` family: the crossing and oblique episodes with one sensor or wheel fault each.

Episode i takes fault kind ``kinds[i % len(kinds)]`` and base family
``base_families[(i // len(kinds)) % len(base_families)]``, so that every kind meets every base
family equally often; the base episode is the base family's episode i for the same benchmark
seed. What fails and when is drawn from the episode's own generator:

* ``sensor_dead`` and ``sensor_stuck`` from t = 0 on a sensor drawn from ``sensors`` (a stuck
  sensor repeats a range drawn from ``stuck_range_m``, a phantom echo, or with odds
  ``stuck_first_prob`` its own first echo);
* ``dropout_burst``: a sensor silent for ``burst_s`` from a time drawn over the first half of
  the reference;
* ``wheel_dead``, ``wheel_slip`` (traction ``slip_fraction``) on a wheel 1-4 from a time drawn
  over ``wheel_start_frac`` of the reference;
* ``encoder_bias`` (``bias_rad_s``, either sign) from t = 0, with the pose estimated by
  odometry (otherwise the bias would not matter).

An episode records ``base_family``, ``fault_kind`` and ``fault_target`` (the sensor or wheel).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mecanav.scenario.families.base import (
    Episode,
    Family,
    StraightOptions,
    check_range,
    make_family,
    reference_duration_s,
    register_family,
    uniform,
)
from mecanav.sim.faults import FAULT_KINDS, SENSOR_KINDS, FaultSpec


@dataclass(frozen=True)
class FaultsOptions(StraightOptions):
    """Which faults, on which base families, when and how strong."""

    base_families: tuple[str, ...] = ("crossing", "oblique")
    """Families whose episodes get a fault."""
    kinds: tuple[str, ...] = FAULT_KINDS
    """Fault kinds, taken in turn."""
    sensors: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    """Sensors (1-6) a sensor fault may hit."""
    stuck_range_m: tuple[float, float] = (0.3, 3.0)
    """Range a stuck sensor repeats [m]."""
    stuck_first_prob: float = 0.5
    """Odds that a stuck sensor repeats its own first echo instead."""
    burst_s: tuple[float, float] = (1.0, 5.0)
    """Duration of a dropout burst [s]."""
    wheel_start_frac: tuple[float, float] = (0.3, 0.6)
    """When a wheel fault starts, as a fraction of the reference's duration."""
    slip_fraction: tuple[float, float] = (0.2, 0.7)
    """Traction left to a slipping wheel."""
    bias_rad_s: tuple[float, float] = (0.2, 1.0)
    """Magnitude of an encoder bias [rad/s]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        unknown = [k for k in self.kinds if k not in FAULT_KINDS]
        if not self.kinds or unknown:
            raise ValueError(f"kinds: must be a non-empty list of {', '.join(FAULT_KINDS)}")
        if not self.base_families or "faults" in self.base_families:
            raise ValueError("base_families: must name other families")
        if not self.sensors or any(not 1 <= s <= 6 for s in self.sensors):
            raise ValueError(f"sensors: must be sensor numbers 1-6 (got {self.sensors!r})")
        check_range("stuck_range_m", self.stuck_range_m, 0.02)
        if not 0.0 <= self.stuck_first_prob <= 1.0:
            raise ValueError(f"stuck_first_prob: must be in [0, 1] (got {self.stuck_first_prob})")
        check_range("burst_s", self.burst_s, 0.01)
        check_range("wheel_start_frac", self.wheel_start_frac)
        check_range("slip_fraction", self.slip_fraction)
        if self.slip_fraction[1] >= 1.0:
            raise ValueError(f"slip_fraction: must lie in [0, 1) (got {self.slip_fraction!r})")
        check_range("bias_rad_s", self.bias_rad_s)


def draw_fault(o: FaultsOptions, kind: str, rng: np.random.Generator) -> FaultSpec:
    """One fault of ``kind`` drawn from the options."""
    duration = reference_duration_s(o.length_m, o.robot_speed_m_s)
    if kind in SENSOR_KINDS:
        sensor = int(rng.choice(o.sensors))
        if kind == "sensor_dead":
            return FaultSpec(kind, sensor=sensor)
        if kind == "sensor_stuck":
            first = rng.random() < o.stuck_first_prob
            value = None if first else round(uniform(rng, o.stuck_range_m), 3)
            return FaultSpec(kind, sensor=sensor, value=value)
        start = uniform(rng, (0.0, duration / 2))
        return FaultSpec(kind, sensor=sensor, start_s=start, end_s=start + uniform(rng, o.burst_s))
    wheel = int(rng.integers(1, 5))
    if kind == "encoder_bias":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return FaultSpec(kind, wheel=wheel, value=sign * uniform(rng, o.bias_rad_s))
    start = uniform(rng, o.wheel_start_frac) * duration
    value = uniform(rng, o.slip_fraction) if kind == "wheel_slip" else None
    return FaultSpec(kind, wheel=wheel, start_s=start, value=value)


@dataclass(frozen=True)
class FaultsFamily:
    """Base families' episodes with one drawn fault each (see the module doc)."""

    name: str
    options: FaultsOptions

    def episode(self, seed: int, index: int) -> Episode:
        """Episode ``index`` for benchmark seed ``seed``, named ``faults_<index>``."""
        o = self.options
        kind = o.kinds[index % len(o.kinds)]
        base_name = o.base_families[(index // len(o.kinds)) % len(o.base_families)]
        straight = {f.name: getattr(o, f.name) for f in dataclasses.fields(StraightOptions)}
        base = make_family(base_name, straight).episode(seed, index)
        rng = np.random.default_rng(np.random.SeedSequence([seed, index, 0xFA017]))
        fault = draw_fault(o, kind, rng)
        scenario = dataclasses.replace(base.scenario, name=f"{self.name}_{index}", faults=(fault,))
        if kind == "encoder_bias":
            perception = dataclasses.replace(scenario.perception, pose_source="odometry")
            scenario = dataclasses.replace(scenario, perception=perception)
        target = fault.sensor if fault.sensor is not None else fault.wheel
        params = base.params | {
            "base_family": base_name,
            "fault_kind": kind,
            "fault_target": int(target),
        }
        return Episode(scenario, params)


@register_family("faults", FaultsOptions)
def faults(options: FaultsOptions) -> Family:
    """Crossings and oblique courses with one sensor or wheel fault each, every kind in turn."""
    return FaultsFamily("faults", options)
