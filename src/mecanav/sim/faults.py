"""Sensor and wheel faults of a run (``[[faults]]``), as time windows applied by the simulator.

Kinds:

* ``sensor_dead``: the sensor's echo line is broken; every reading in the window is invalid
  and discarded, so the tracker gets no reading from it (neither an echo nor a silence);
* ``sensor_stuck``: the sensor repeats one range whenever it fires: ``value`` [m], or, without
  a value, the first reading of the window;
* ``dropout_burst``: the sensor fires but hears nothing (no echo, NaN) during the window;
* ``wheel_dead``: the motor gives no torque (the wheel still rolls, with its friction);
* ``wheel_slip``: the wheel transmits only the fraction ``value`` of its motor torque;
* ``encoder_bias``: the wheel's encoder reads ``value`` [rad/s] too fast, which odometry
  integrates (it matters with ``perception.pose_source = "odometry"``).

A fault is active for start_s <= t < end_s (end_s None: to the end). Sensors are numbered
1-6 and wheels 1-4 (FL, FR, RL, RR), as in the trace. The wheel kinds act in the integrate
phase as an (N, 4) factor on the commanded torque and an (N, 4) bias on the encoder speeds;
the sensor kinds act on the (N, S) readings right after the sonar reads. Faults are per world:
the schedule holds every world's faults in flat arrays, and work is proportional to the
faults active at t. A time may be one for all worlds (the simulator's clock) or (N,) each
world's own (:mod:`mecanav.sim.stepper`), and the rows of some worlds may be taken out of a
schedule or replaced by another's (:meth:`FaultSchedule.take`, :meth:`FaultSchedule.splice`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mecanav.bounds import bounded, check_bounds

SENSOR_KINDS = ("sensor_dead", "sensor_stuck", "dropout_burst")
WHEEL_KINDS = ("wheel_dead", "wheel_slip", "encoder_bias")
FAULT_KINDS = SENSOR_KINDS + WHEEL_KINDS
_VALUE_NEEDED = {
    "wheel_slip": "the traction fraction in [0, 1)",
    "encoder_bias": "the bias [rad/s]",
}
_NO_VALUE = ("sensor_dead", "dropout_burst", "wheel_dead")
_DEAD, _STUCK, _DROPOUT, _WHEEL_DEAD, _SLIP, _BIAS = range(6)
_ARRAYS = ("code", "index", "start_s", "end_s", "value")
"""The per-fault arrays of a schedule besides ``world``."""


@dataclass(frozen=True)
class FaultSpec:
    """One ``[[faults]]`` table: what fails, which sensor or wheel, when, and how much."""

    kind: str
    """One of FAULT_KINDS."""
    sensor: int | None = bounded(None, "[1, 64]")
    """Sensor number (1-based) of a sensor kind."""
    wheel: int | None = bounded(None, "[1, 4]")
    """Wheel number 1-4 (FL, FR, RL, RR) of a wheel kind."""
    start_s: float = bounded(0.0, "[0, 3600]", "s")
    """Start of the fault [s]."""
    end_s: float | None = bounded(None, "(0, 3600]", "s")
    """End of the fault [s] (None: to the end of the run)."""
    value: float | None = bounded(None, "[-100, 100]")
    """wheel_slip: traction fraction [0, 1); encoder_bias: [rad/s]; sensor_stuck: range [m]."""

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"kind: must be one of {list(FAULT_KINDS)} (got {self.kind!r})")
        check_bounds(self)
        sensor_kind = self.kind in SENSOR_KINDS
        needed, other = ("sensor", "wheel") if sensor_kind else ("wheel", "sensor")
        if getattr(self, needed) is None:
            raise ValueError(f"{needed}: required by kind = {self.kind!r}")
        if getattr(self, other) is not None:
            raise ValueError(f"{other}: not used by kind = {self.kind!r} (it needs {needed})")
        if self.end_s is not None and not self.end_s > self.start_s:
            raise ValueError(
                f"end_s: must be after start_s = {self.start_s:g} (got {self.end_s:g})"
            )
        self._check_value()

    def _check_value(self) -> None:
        if self.kind in _NO_VALUE and self.value is not None:
            raise ValueError(f"value: not used by kind = {self.kind!r} (got {self.value:g})")
        if self.kind in _VALUE_NEEDED and self.value is None:
            raise ValueError(f"value: kind = {self.kind!r} needs {_VALUE_NEEDED[self.kind]}")
        if self.kind == "wheel_slip" and not 0.0 <= self.value < 1.0:
            raise ValueError(f"value: a traction fraction must be in [0, 1) (got {self.value:g})")
        if self.kind == "sensor_stuck" and self.value is not None and not self.value >= 0.0:
            raise ValueError(f"value: a stuck range must be >= 0 m (got {self.value:g})")

    @property
    def label(self) -> str:
        """Short name, e.g. ``"wheel_dead:w3"`` or ``"sensor_stuck:s1"``."""
        if self.kind in SENSOR_KINDS:
            return f"{self.kind}:s{self.sensor}"
        return f"{self.kind}:w{self.wheel}"

    def as_dict(self) -> dict:
        """The fault as a JSON-ready dict (end_s and value None when not given)."""
        return {
            "kind": self.kind,
            "sensor": self.sensor,
            "wheel": self.wheel,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "value": self.value,
        }


@dataclass(frozen=True, eq=False)
class FaultSchedule:
    """Every fault of N worlds in flat arrays of length F (one row per fault)."""

    n_worlds: int
    world: np.ndarray
    """(F,) world of each fault."""
    code: np.ndarray
    """(F,) kind index into FAULT_KINDS."""
    index: np.ndarray
    """(F,) 0-based sensor or wheel."""
    start_s: np.ndarray
    """(F,) start [s]."""
    end_s: np.ndarray
    """(F,) end [s] (inf: none)."""
    value: np.ndarray
    """(F,) value (NaN: none)."""
    specs: tuple[tuple[FaultSpec, ...], ...]
    """Each world's faults as given."""

    @classmethod
    def from_specs(cls, per_world: Sequence[Sequence[FaultSpec]]) -> FaultSchedule | None:
        """The schedule of N worlds' faults, or None when no world has any."""
        rows = [(w, f) for w, faults in enumerate(per_world) for f in faults]
        if not rows:
            return None
        return cls(
            n_worlds=len(per_world),
            world=np.array([w for w, _ in rows], dtype=np.intp),
            code=np.array([FAULT_KINDS.index(f.kind) for _, f in rows], dtype=np.intp),
            index=np.array([(f.sensor or f.wheel) - 1 for _, f in rows], dtype=np.intp),
            start_s=np.array([f.start_s for _, f in rows]),
            end_s=np.array([math.inf if f.end_s is None else f.end_s for _, f in rows]),
            value=np.array([math.nan if f.value is None else f.value for _, f in rows]),
            specs=tuple(tuple(f) for f in per_world),
        )

    @classmethod
    def empty(cls, n_worlds: int) -> FaultSchedule:
        """A schedule of N worlds without faults (F = 0)."""
        ints, floats = np.zeros(0, dtype=np.intp), np.zeros(0)
        return cls(n_worlds, ints, ints, ints, floats, floats, floats, ((),) * n_worlds)

    def active(self, t_s: float | np.ndarray) -> np.ndarray:
        """(F,) bool: the faults active at t_s [s], one time for all worlds or (N,) each
        world's own."""
        if np.ndim(t_s) > 0:
            t_s = np.asarray(t_s, dtype=float)[self.world]
        return (self.start_s <= t_s) & (t_s < self.end_s)

    def take(self, rows: np.ndarray) -> tuple[FaultSchedule, np.ndarray]:
        """The faults of the worlds ``rows`` (sorted, distinct indices), renumbered 0..R-1,
        and the indices (F_r,) of those faults in this schedule."""
        kept = np.flatnonzero(np.isin(self.world, rows))
        world = np.searchsorted(rows, self.world[kept]).astype(np.intp)
        arrays = {name: getattr(self, name)[kept] for name in _ARRAYS}
        specs = tuple(self.specs[r] for r in rows)
        return FaultSchedule(len(rows), world=world, specs=specs, **arrays), kept

    def splice(self, rows: np.ndarray, other: FaultSchedule) -> FaultSchedule:
        """This schedule with the faults of worlds ``rows`` replaced by ``other``'s worlds
        0..R-1 (world j of ``other`` becomes world ``rows[j]``); the other worlds' faults keep
        their order, the new ones follow."""
        rows = np.asarray(rows, dtype=np.intp)
        kept = np.flatnonzero(~np.isin(self.world, rows))
        world = np.concatenate([self.world[kept], rows[other.world]]).astype(np.intp)
        arrays = {
            name: np.concatenate([getattr(self, name)[kept], getattr(other, name)])
            for name in _ARRAYS
        }
        specs = list(self.specs)
        for j, r in enumerate(rows):
            specs[r] = other.specs[j]
        return FaultSchedule(self.n_worlds, world=world, specs=tuple(specs), **arrays)

    def stuck_values(self) -> np.ndarray:
        """(F,) the ranges the stuck sensors start holding: the fault's value, NaN until
        first read (and for the other kinds)."""
        return np.where(self.code == _STUCK, self.value, np.nan)

    def _rows(self, t_s: float | np.ndarray, codes: tuple[int, ...]) -> np.ndarray:
        """Indices of the faults of the given kind codes active at t_s."""
        kind = self.code == codes[0]
        for c in codes[1:]:
            kind |= self.code == c
        return np.flatnonzero(self.active(t_s) & kind)

    @property
    def has_sensor_faults(self) -> bool:
        """Whether any world has a sensor fault."""
        return bool(np.any(self.code <= _DROPOUT))

    @property
    def has_wheel_faults(self) -> bool:
        """Whether any world has a wheel fault (dead or slipping)."""
        return bool(np.any(np.isin(self.code, (_WHEEL_DEAD, _SLIP))))


def wheel_factor(schedule: FaultSchedule | None, t_s: float | np.ndarray) -> np.ndarray | None:
    """(N, 4) factor on the commanded torque at t_s [s] (one time, or (N,) per world), 0 dead,
    the fraction slipping, or None when no wheel fault is active."""
    if schedule is None:
        return None
    rows = schedule._rows(t_s, (_WHEEL_DEAD, _SLIP))
    if rows.size == 0:
        return None
    factor = np.ones((schedule.n_worlds, 4))
    value = _traction(schedule)[rows]
    np.multiply.at(factor, (schedule.world[rows], schedule.index[rows]), value)
    return factor


def _traction(schedule: FaultSchedule) -> np.ndarray:
    """(F,) the torque factor of each fault while active: 0 dead, the value slipping (the
    other kinds' entries are not read)."""
    return np.where(schedule.code == _WHEEL_DEAD, 0.0, schedule.value)


def wheel_factors(schedule: FaultSchedule | None, t_s: np.ndarray) -> np.ndarray | None:
    """(T, N, 4) :func:`wheel_factor` at each of the times t_s (T,) [s] at once, or None when
    no wheel fault is active at any of them."""
    if schedule is None:
        return None
    kind = (schedule.code == _WHEEL_DEAD) | (schedule.code == _SLIP)
    t = np.asarray(t_s, dtype=float)[:, None]
    active = (schedule.start_s <= t) & (t < schedule.end_s) & kind  # (T, F)
    if not active.any():
        return None
    factor = np.ones((len(t), schedule.n_worlds, 4))
    ticks, rows = np.nonzero(active)
    value = _traction(schedule)[rows]
    np.multiply.at(factor, (ticks, schedule.world[rows], schedule.index[rows]), value)
    return factor


def encoder_bias(schedule: FaultSchedule | None, t_s: float) -> np.ndarray | None:
    """(N, 4) bias added to the encoder speeds at t_s [rad/s], or None when none is active."""
    if schedule is None:
        return None
    rows = schedule._rows(t_s, (_BIAS,))
    if rows.size == 0:
        return None
    bias = np.zeros((schedule.n_worlds, 4))
    np.add.at(bias, (schedule.world[rows], schedule.index[rows]), schedule.value[rows])
    return bias


def stuck_init(schedule: FaultSchedule | None, n_sensors: int) -> np.ndarray | None:
    """(F,) ranges held by the stuck sensors: the fault's value, NaN until first read."""
    if schedule is None or not schedule.has_sensor_faults:
        return None
    return np.where(schedule.code == _STUCK, schedule.value, np.nan)


def apply_sensor_faults(
    schedule: FaultSchedule | None,
    held: np.ndarray | None,
    t_s: float | np.ndarray,
    ranges: np.ndarray,
    fired: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The readings as the faulty sensors give them, right after the sonar read.

    Args:
        schedule: The run's faults (None: readings unchanged).
        held: (F,) ranges of stuck sensors from :func:`stuck_init` (updated copy returned).
        t_s: Time of the reading [s], or (N,) each world's own.
        ranges: (N, S) ranges [m], NaN for no echo.
        fired: (S,) or (N, S) bool, the sensors that fired.

    Returns:
        (ranges (N, S), fired (S,) or (N, S), held): a dead sensor's reading is discarded
        (fired False, NaN); a stuck one reads its held range; a dropout reads NaN.
    """
    if schedule is None or held is None:
        return ranges, fired, held
    rows = schedule._rows(t_s, (_DEAD, _STUCK, _DROPOUT))
    if rows.size == 0:
        return ranges, fired, held
    w, s, code = schedule.world[rows], schedule.index[rows], schedule.code[rows]
    fired_nw = np.broadcast_to(fired, ranges.shape)
    hit = fired_nw[w, s]  # the faults whose sensor fired now
    rows, w, s, code = rows[hit], w[hit], s[hit], code[hit]
    if rows.size == 0:
        return ranges, fired, held
    ranges = ranges.copy()
    held = held.copy()
    stuck = code == _STUCK
    first = stuck & np.isnan(held[rows])
    held[rows[first]] = ranges[w[first], s[first]]
    ranges[w[stuck], s[stuck]] = held[rows[stuck]]
    silent = ~stuck
    ranges[w[silent], s[silent]] = np.nan
    dead = code == _DEAD
    if dead.any():
        fired_nw = fired_nw.copy()
        fired_nw[w[dead], s[dead]] = False
        fired = fired_nw
    return ranges, fired, held


def active_labels(specs: Sequence[FaultSpec], times_s: np.ndarray) -> list[str]:
    """One world's active faults at each time, as ``;``-joined labels ("" when none)."""
    out = []
    for t in np.asarray(times_s, dtype=float):
        on = [f.label for f in specs if f.start_s <= t and (f.end_s is None or t < f.end_s)]
        out.append(";".join(on))
    return out
