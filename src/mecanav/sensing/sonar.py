"""Array of HC-SR04 ultrasonic range sensors, batch-first.

Each sensor is modelled, as simulators usually do (e.g. Gazebo's sonar), as a planar cone of
half-angle fov/2 returning the distance from its mount point to the nearest point of any
obstacle disc inside the cone, within [range_min, range_max], plus range-dependent Gaussian
noise, quantization and random dropouts. A missing echo is NaN. :class:`SonarArray` is the
sensor ``"sonar"`` of :data:`mecanav.sensing.base.SENSORS`; its layout lives in
:mod:`mecanav.sensing.layout` (re-exported here).

Shapes: N worlds, S sensors, K obstacle slots. Body frame X forward, Y left, angles CCW.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from mecanav.bounds import bounded
from mecanav.numerics import row_broadcast
from mecanav.sensing import noise
from mecanav.sensing.base import Readings, WorldSnapshot, register_sensor
from mecanav.sensing.layout import SonarLayout, sensor_poses
from mecanav.types import built

__all__ = [
    "DROPOUT_STREAM",
    "FIRING_MODES",
    "NOISE_STREAM",
    "SonarArray",
    "SonarConfig",
    "SonarLayout",
    "due_sensors",
    "exact_ranges",
    "firing_times",
    "measure",
    "sensor_poses",
]

FIRING_MODES = ("simultaneous", "groups")
NOISE_STREAM = 0
"""Counter-based noise stream of the range noise (see :mod:`mecanav.sensing.noise`)."""
DROPOUT_STREAM = 1
"""Counter-based noise stream of the dropouts."""
_SLOT_EPS = 1e-9
"""Slack (in cycles) when converting times to firing slots, absorbing float drift of t = k dt."""
_BLOCK_ELEMENTS = 16384
"""(obstacle, world, sensor) entries :func:`exact_ranges` works on at a time."""
_FILTER_MIN_ELEMENTS = 4096
"""Batches with fewer (obstacle, world, sensor) entries take :func:`_nearest_small`: there the
per-call overhead of blocks and of selecting the discs that may meet a cone exceeds the gain."""


@dataclass(frozen=True)
class SonarConfig:
    """Sensor model and firing schedule of the sonar array (SI units).

    Defaults follow the HC-SR04 datasheet (range 2-400 cm, ~3 mm resolution, 15 degree
    measuring angle, measurement cycle > 60 ms); sources in docs/sonar.md.
    The noise standard deviation is ``noise_std_m + noise_range_frac * range``.
    """

    enabled: bool = True
    fov_deg: float = bounded(15.0, "(0, 180)", "deg")
    range_min_m: float = bounded(0.02, "[0, 100]", "m")
    range_max_m: float = bounded(4.0, "(0, 100]", "m")
    quantization_m: float = bounded(0.003, "[0, 1]", "m")
    noise_std_m: float = bounded(0.003, "[0, 10]", "m")
    """Range-independent noise [m]; bench tests report sigma 0.1-0.5 cm (docs/sonar.md)."""
    noise_range_frac: float = bounded(0.01, "[0, 10]")
    """Noise growing with range [1] (*assumed*; bench tests report ~3.5% error, docs/sonar.md)."""
    dropout_prob: float = bounded(0.0, "[0, 1]")
    cycle_s: float = bounded(0.06, "[0.001, 10]", "s")
    firing: str = "simultaneous"
    groups: tuple[tuple[int, ...], ...] = ((1, 2), (3, 6), (4, 5))
    """1-based sensor numbers fired together when firing="groups", in firing order."""
    layout: SonarLayout = field(default_factory=SonarLayout.paper)

    def __post_init__(self) -> None:
        if not 0 < self.fov_deg < 180:
            raise ValueError(f"fov_deg: must be in (0, 180) (got {self.fov_deg!r})")
        if not 0 <= self.range_min_m < self.range_max_m:
            raise ValueError(
                f"range_min_m: must satisfy 0 <= range_min_m < range_max_m "
                f"(got {self.range_min_m!r}, range_max_m={self.range_max_m!r})"
            )
        if not math.isfinite(self.range_max_m):
            raise ValueError(f"range_max_m: must be finite (got {self.range_max_m!r})")
        for name in ("quantization_m", "noise_std_m", "noise_range_frac"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be finite and >= 0 (got {value!r})")
        if not 0 <= self.dropout_prob <= 1:
            raise ValueError(f"dropout_prob: must be in [0, 1] (got {self.dropout_prob!r})")
        if not (math.isfinite(self.cycle_s) and self.cycle_s > 0):
            raise ValueError(f"cycle_s: must be finite and > 0 (got {self.cycle_s!r})")
        if self.firing not in FIRING_MODES:
            raise ValueError(f"firing: must be one of {FIRING_MODES} (got {self.firing!r})")
        if self.firing == "groups":
            _check_groups(self.groups, self.layout.n_sensors)

    @property
    def fov_rad(self) -> float:
        """Full cone angle [rad]."""
        return math.radians(self.fov_deg)

    @property
    def n_groups(self) -> int:
        """G, the number of firing slots per round (1 when all sensors fire together)."""
        return len(self.groups) if self.firing == "groups" else 1

    @property
    def refresh_period_s(self) -> float:
        """Time between two firings of the same sensor, G * cycle_s [s]."""
        return self.n_groups * self.cycle_s

    @cached_property
    def sensor_group(self) -> np.ndarray:
        """0-based firing slot of each sensor within a round, shape (S,) int, read-only."""
        out = np.zeros(self.layout.n_sensors, dtype=np.int64)
        if self.firing == "groups":
            for g, members in enumerate(self.groups):
                out[np.asarray(members) - 1] = g
        out.setflags(write=False)
        return out


def _check_groups(groups: tuple[tuple[int, ...], ...], n_sensors: int) -> None:
    """ValueError unless every sensor 1..S is in exactly one non-empty group."""
    flat = [s for g in groups for s in g]
    if any(len(g) == 0 for g in groups) or sorted(flat) != list(range(1, n_sensors + 1)):
        raise ValueError(
            f"groups: every sensor 1..{n_sensors} must be in exactly one non-empty group "
            f"(got {groups!r})"
        )


def _to_sensor_frame(
    rel_x: np.ndarray, rel_y: np.ndarray, ux: np.ndarray, uy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(along, |across|) coordinates of centres relative to apexes; overwrites rel_x, rel_y."""
    along = rel_x * ux
    along += np.multiply(rel_y, uy)
    across = np.multiply(rel_y, ux, out=rel_y)
    across -= np.multiply(rel_x, uy, out=rel_x)
    return along, np.abs(across, out=across)


def _may_meet_cone(
    along: np.ndarray, across: np.ndarray, radius: np.ndarray, half_angle_rad: float
) -> np.ndarray:
    """Flat indices of the discs that may meet the cone; the others' range is inf.

    ``radius`` broadcasts to the shape of ``along``. A disc whose centre lies more than its
    radius beyond the edge line on its side (offset
    ``across cos a - along sin a``, ``across`` >= 0) misses the cone. The test keeps a margin of
    1e-6 (1 + 2 max(|along|, across)) [m], far beyond the rounding errors of
    :func:`_nearest_in_cone`: for every disc left out it finds no hit as well (the first-hit
    discriminant is negative by much more than its error), so leaving them out changes
    nothing. NaN entries are kept.
    """
    # In place (*=, -=) on the offset temporary.
    if along.size == 0:
        return np.zeros(0, dtype=np.intp)
    ch, sh = math.cos(half_angle_rad), math.sin(half_angle_rad)
    scale = max(float(np.max(np.abs(along))), float(np.max(across)))
    offset = across * ch
    offset -= along * sh
    return np.flatnonzero(~(offset > radius + 1e-6 * (1.0 + 2.0 * scale)))


def _nearest_in_cone(
    along: np.ndarray, across: np.ndarray, radius: np.ndarray, half_angle_rad: float
) -> np.ndarray:
    """Distance from the apex to the nearest point of each disc inside the cone, inf if none.

    Computed in place to spare the allocator; ``along`` and ``across`` are overwritten.

    Args:
        along: Centre coordinate along the cone axis, apex at the origin.
        across: Absolute centre coordinate across the axis, same shape.
        radius: Disc radii, broadcastable to that shape.
        half_angle_rad: Cone half-angle, in (0, pi/2).

    Returns:
        Distances, 0 where the apex lies inside a disc.
    """
    ch, sh = math.cos(half_angle_rad), math.sin(half_angle_rad)
    d = along * along
    d += np.multiply(across, across)
    c = d - radius * radius  # d² - R², > 0 iff the apex is outside the disc
    np.sqrt(d, out=d)
    centre_in_cone = across * ch <= along * sh
    # b: projection of the centre on the edge ray on its own side. The first hit
    # t = c / (b + sqrt(b² - c)) is the cancellation-free form of b - sqrt(b² - c).
    b = np.multiply(along, ch, out=along)
    b += np.multiply(across, sh, out=across)
    t = np.multiply(b, b, out=across)
    t -= c
    no_hit = (t < 0) | (b <= 0)
    with np.errstate(divide="ignore", invalid="ignore"):  # only where there is no hit
        np.sqrt(t, out=t)
        t += b
        np.divide(c, t, out=t)
    np.copyto(t, np.inf, where=no_hit)
    d -= radius
    np.copyto(t, d, where=centre_in_cone)
    np.copyto(t, 0.0, where=c <= 0)
    return t


def exact_ranges(
    sensor_poses: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    fov_rad: float,
    range_min_m: float,
    range_max_m: float,
) -> np.ndarray:
    """Noise-free sonar ranges: nearest point of any disc inside each sensor's cone.

    For one disc (centre c at distance d, radius R; apex a, half-angle alpha < 90 degrees) the
    disc and the cone are convex, so their intersection is convex and |p - a| has a single
    minimum over it. If the direction to c is inside the cone, the nearest point of the whole
    disc, a + (d - R)(c - a)/d, is in the cone: the range is d - R. Otherwise the minimum lies on
    the cone's boundary: were it interior to the cone it would be a local, hence (convexity) the
    global minimum over the disc alone, which lies along c - a, outside the cone. The boundary
    is the two edge rays. The first hit b - sqrt(b² - (d² - R²)) of a ray whose projection of c
    is b decreases with b, and the edge on the centre's side has the larger b (and hits whenever
    the other does), so only that edge is needed. An apex inside a disc gives 0. Obstacles do
    not shadow one another beyond "nearest wins".

    Args:
        sensor_poses: Sensor (x, y, axis heading) in the world, (N, S, 3).
        centres: Obstacle centres (N, K, 2); may be NaN where inactive.
        radii: Obstacle radii (N, K).
        active: (N, K) mask; inactive slots are ignored.
        fov_rad: Full cone angle [rad], in (0, pi).
        range_min_m: Shortest reportable range [m].
        range_max_m: Longest reportable range [m].

    Returns:
        (N, S) range [m] from each mount point, NaN where the nearest hit is outside
        [range_min_m, range_max_m] or there is none.
    """
    # Work in (K, S, N) C-order: elementwise ops stream through memory (the operands broadcast
    # along K and S have N innermost) and the min over K reduces whole (S, N) planes. The worlds
    # go in blocks of about _BLOCK_ELEMENTS entries, so that the temporaries stay small (in
    # cache, and without the page faults of large fresh allocations). Discs that cannot meet a
    # cone are left out of the range computation (:func:`_may_meet_cone`).
    n, s = sensor_poses.shape[:2]
    k = centres.shape[1]
    if n * k * s < _FILTER_MIN_ELEMENTS:
        nearest = _nearest_small(sensor_poses, centres, radii, active, fov_rad)
    else:
        nearest = _nearest_blocked(sensor_poses, centres, radii, active, fov_rad)
    valid = (nearest >= range_min_m) & (nearest <= range_max_m)
    return np.where(valid, nearest, np.nan)


def _nearest_small(
    sensor_poses: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    fov_rad: float,
) -> np.ndarray:
    """(N, S) nearest hit of :func:`exact_ranges` (inf for none), every disc at once in
    (K, N, S) order: for small batches, where the per-call overhead dominates."""
    # The (K, N, S) temporaries are overwritten by the helpers (in place) and reduced.
    heading = sensor_poses[..., 2]
    rel_x = np.ascontiguousarray(centres[..., 0].T)[..., None] - sensor_poses[..., 0]
    rel_y = np.ascontiguousarray(centres[..., 1].T)[..., None] - sensor_poses[..., 1]
    along, across = _to_sensor_frame(rel_x, rel_y, np.cos(heading), np.sin(heading))
    radius = np.ascontiguousarray(radii.T)[..., None]
    per_disc = _nearest_in_cone(along, across, radius, 0.5 * fov_rad)
    np.copyto(per_disc, np.inf, where=~np.ascontiguousarray(active.T)[..., None])
    return np.min(per_disc, axis=0, initial=np.inf)


def _nearest_blocked(
    sensor_poses: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    fov_rad: float,
) -> np.ndarray:
    """(N, S) nearest hit of :func:`exact_ranges` (inf for none), by blocks of worlds, leaving
    out the discs that cannot meet a cone: for large batches."""
    # The per-block temporaries are overwritten by the helpers (in place); the reduction
    # writes into the preallocated result (out=).
    n, s = sensor_poses.shape[:2]
    k = centres.shape[1]
    heading = sensor_poses[..., 2]
    ux, uy = np.cos(heading).T.copy(), np.sin(heading).T.copy()
    sx, sy = sensor_poses[..., 0].T.copy(), sensor_poses[..., 1].T.copy()
    cx = np.ascontiguousarray(centres[..., 0].T)
    cy = np.ascontiguousarray(centres[..., 1].T)
    radius = np.ascontiguousarray(np.broadcast_to(radii, (n, k)).T)
    inactive = ~np.ascontiguousarray(np.broadcast_to(active, (n, k)).T)
    nearest = np.empty((s, n))
    n_blocks = -(-n * k * s // _BLOCK_ELEMENTS)
    step = max(1, -(-n // max(1, n_blocks)))
    for lo in range(0, n, step):
        b = slice(lo, lo + step)
        rel_x = cx[:, None, b] - sx[:, b]
        rel_y = cy[:, None, b] - sy[:, b]
        along, across = _to_sensor_frame(rel_x, rel_y, ux[:, b], uy[:, b])
        r_b = radius[:, None, b]
        per_disc = np.full(along.shape, np.inf)
        meet = _may_meet_cone(along, across, r_b, 0.5 * fov_rad)
        if meet.size:
            width = along.shape[2]  # the disc of entry (k, s, j) is radius[k, lo + j]
            r_meet = np.take(radius[:, b], meet // (s * width) * width + meet % width)
            per_disc.reshape(-1)[meet] = _nearest_in_cone(
                np.take(along, meet), np.take(across, meet), r_meet, 0.5 * fov_rad
            )
        np.copyto(per_disc, np.inf, where=inactive[:, None, b])
        np.min(per_disc, axis=0, initial=np.inf, out=nearest[:, b])
    return np.ascontiguousarray(nearest.T)


def measure(exact: np.ndarray, config: SonarConfig, seeds: np.ndarray, counter: int) -> np.ndarray:
    """Noisy sensor readings from exact ranges.

    Steps: add Gaussian noise with sigma = noise_std_m + noise_range_frac * range; round to a
    multiple of quantization_m (if > 0); clip to [range_min_m, range_max_m] (an echo stays an
    echo, so a clipped value may lie off the quantization grid); drop each reading with
    probability dropout_prob (NaN). NaN inputs (no echo) stay NaN. With zero noise, zero
    quantization and no dropout the output equals ``exact`` bit for bit (ranges inside limits).

    Args:
        exact: Exact ranges (N, S) from :func:`exact_ranges`, NaN for no echo.
        config: Sensor model.
        seeds: Per-world noise seeds (N,); world i's noise depends on seeds[i] and counter only.
        counter: Draw counter, e.g. the control tick index; use a new value for every reading.

    Returns:
        (N, S) readings [m], NaN for no echo or dropout.
    """
    tail = exact.shape[1:]
    out = exact
    if config.noise_std_m > 0 or config.noise_range_frac > 0:
        sigma = config.noise_std_m + config.noise_range_frac * exact
        out = exact + sigma * noise.normal(seeds, counter, tail, stream=NOISE_STREAM)
    if config.quantization_m > 0:
        out = np.round(out / config.quantization_m) * config.quantization_m
    out = np.clip(out, config.range_min_m, config.range_max_m)
    if config.dropout_prob > 0:
        dropped = noise.uniform(seeds, counter, tail, stream=DROPOUT_STREAM) < config.dropout_prob
        out = np.where(dropped, np.nan, out)
    return out


def _slot(t: float, cycle_s: float) -> int:
    """Index of the last firing slot at or before time t (-1 before the first, at t = 0)."""
    if t < 0:
        return -1
    return math.floor(t / cycle_s + _SLOT_EPS)


def due_sensors(t_prev: float, t_now: float, config: SonarConfig) -> np.ndarray:
    """Which sensors fire in the interval (t_prev, t_now], shape (S,) bool.

    Slot m fires at m * cycle_s, m = 0, 1, 2, ...; simultaneous firing fires every sensor at
    every slot, group firing fires group m mod G at slot m. To fire at t = 0 pass t_prev < 0.
    Consecutive intervals (t0, t1], (t1, t2], ... see every slot exactly once.
    """
    n = config.layout.n_sensors
    if not config.enabled or t_now <= t_prev:
        return np.zeros(n, dtype=bool)
    lo, hi = _slot(t_prev, config.cycle_s), _slot(t_now, config.cycle_s)
    g, n_groups = config.sensor_group, config.n_groups
    # Number of slots m in (lo, hi] with m = g (mod G).
    count = np.floor_divide(hi - g, n_groups) - np.floor_divide(lo - g, n_groups)
    return count > 0


def due_per_world(t_prev: np.ndarray, t_now: np.ndarray, config: SonarConfig) -> np.ndarray:
    """:func:`due_sensors` of N worlds each on its own interval (t_prev[i], t_now[i]], (N, S).

    Row i equals ``due_sensors(t_prev[i], t_now[i], config)``.
    """
    t_prev, t_now = np.asarray(t_prev, dtype=float), np.asarray(t_now, dtype=float)
    n = config.layout.n_sensors
    if not config.enabled:
        return np.zeros((len(t_now), n), dtype=bool)

    def slot(t: np.ndarray) -> np.ndarray:
        return np.where(t < 0, -1, np.floor(t / config.cycle_s + _SLOT_EPS)).astype(np.int64)

    lo, hi = slot(t_prev)[:, None], slot(t_now)[:, None]
    g, n_groups = config.sensor_group[None, :], config.n_groups
    count = np.floor_divide(hi - g, n_groups) - np.floor_divide(lo - g, n_groups)
    return (count > 0) & (t_now > t_prev)[:, None]


def firing_times(config: SonarConfig, duration_s: float) -> tuple[np.ndarray, ...]:
    """Firing instants in [0, duration_s] of each sensor, one array per sensor."""
    if not config.enabled:
        return tuple(np.empty(0) for _ in range(config.layout.n_sensors))
    slots = np.arange(_slot(duration_s, config.cycle_s) + 1)
    groups = config.sensor_group
    return tuple(slots[slots % config.n_groups == g] * config.cycle_s for g in groups)


_COMPILED: list = []
"""The kernel module, once imported (numba loads only when the kernel is first used)."""


def _compiled_module() -> Any:
    if not _COMPILED:
        from mecanav.sensing import compiled

        _COMPILED.append(compiled)
    return _COMPILED[0]


@register_sensor("sonar", SonarConfig)
class SonarArray:
    """The sonar array of N robots: schedule, geometry and noise in one call (a Sensor)."""

    name = "sonar"

    def __init__(self, config: SonarConfig, compiled: bool = True) -> None:
        """Store the configuration (validated by SonarConfig).

        Args:
            config: The sensor model and schedule.
            compiled: Read with the numba kernel of :mod:`mecanav.sensing.compiled` (else with
                the numpy functions of this module, the reference it is tested against).
        """
        self.config = config
        self.compiled = compiled
        self._constants: tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None = None
        self._due_cache: dict[tuple[int, int], tuple[np.ndarray, bool]] = {}
        self._groups = config.n_groups
        self._noisy = max(config.noise_std_m, config.noise_range_frac, config.dropout_prob) > 0
        self._obstacles: tuple[np.ndarray, ...] | None = None
        """(read-only radii, mask, the kernel's copies of them) of the latest reading."""

    def with_kernels(self, compiled: bool) -> SonarArray:
        """The same sensor reading with the compiled kernel or with the numpy reference."""
        return SonarArray(self.config, compiled)

    @property
    def layout(self) -> SonarLayout:
        """Where the sensors sit and point."""
        return self.config.layout

    @property
    def n_sensors(self) -> int:
        """S, the number of sensors."""
        return self.config.layout.n_sensors

    @property
    def range_max_m(self) -> float:
        """Longest range a sensor reports [m]."""
        return self.config.range_max_m

    def meta(self) -> dict[str, Any]:
        """The layout and the whole configuration, kept by a recording as ``sonar_layout`` and
        ``sonar_config``."""
        return {"sonar_layout": self.config.layout, "sonar_config": self.config}

    def read(
        self,
        poses: np.ndarray,
        world: WorldSnapshot,
        seeds: np.ndarray,
        tick: int,
        t_prev: float,
        t: float,
    ) -> Readings:
        """Readings of the sensors due in (t_prev, t] (see :class:`mecanav.sensing.base.Sensor`).

        Args:
            poses: Robot poses (N, 3) in the world.
            world: The obstacles at ``t`` (centres, radii, active mask).
            seeds: Per-world noise seeds (N,).
            tick: Noise counter of this reading, e.g. the tick index.
            t_prev: End of the previous reading interval [s].
            t: Current time [s].

        Returns:
            Ranges (N, S) [m], NaN for no echo, dropout or a sensor not fired; the fired mask
            as an (N, S) broadcast of the schedule's (S,).
        """
        ranges, fired = self.ranges(
            poses, world.centres_m, world.radii_m, world.active, seeds, tick, t_prev, t
        )
        n = ranges.shape[0]
        # (one world: a writable view of this reading's own mask, which kernels take as it is)
        mask = fired[None] if n == 1 else row_broadcast(fired, n)
        return built(Readings, ranges_m=ranges, fired=mask, layout=self.config.layout)

    def ranges(
        self,
        robot_pose: np.ndarray,
        centres: np.ndarray,
        radii: np.ndarray,
        active: np.ndarray,
        seeds: np.ndarray,
        counter: int,
        t_prev: float,
        t_now: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`read` from the obstacle arrays, as (ranges (N, S) [m], fired (S,)).

        Args:
            robot_pose: Robot poses (N, 3) in the world.
            centres: Obstacle centres (N, K, 2).
            radii: Obstacle radii (N, K).
            active: Obstacle mask (N, K).
            seeds: Per-world noise seeds (N,).
            counter: Noise counter of this reading, e.g. the tick index.
            t_prev: End of the previous reading interval [s].
            t_now: Current time [s].
        """
        cfg = self.config
        if self.compiled:
            fired, any_fired = self._due(t_prev, t_now)
        else:
            fired = due_sensors(t_prev, t_now, cfg)
            any_fired = bool(fired.any())
        if not any_fired:
            exact = np.empty((robot_pose.shape[0], fired.shape[0]))
            exact.fill(np.nan)  # (np.full's values, at a third of its cost)
            # No echo: all NaN whatever the noise, none drawn (the draw's arguments checked)
            if self._noisy:
                noise.checked_seeds(seeds, counter)
            return exact, fired
        if self.compiled:
            return self._compiled_ranges(robot_pose, centres, radii, active, seeds, counter, fired)
        exact = np.full((robot_pose.shape[0], self.n_sensors), np.nan)
        poses = sensor_poses(cfg.layout, robot_pose)[:, fired]
        exact[:, fired] = exact_ranges(
            poses, centres, radii, active, cfg.fov_rad, cfg.range_min_m, cfg.range_max_m
        )
        # Noise is drawn for all S sensors so that a sensor's noise never depends on the others.
        return measure(exact, cfg, seeds, counter), fired

    def _due(self, t_prev: float, t_now: float) -> tuple[np.ndarray, bool]:
        """(:func:`due_sensors`, whether any sensor is due), remembered: which sensors fire
        depends only on the first slot's place in the round, lo mod G, and on the number of
        slots, hi - lo (all fire from G on)."""
        cfg = self.config
        if not cfg.enabled or t_now <= t_prev:
            fired = due_sensors(t_prev, t_now, cfg)
            return fired, bool(fired.any())
        cycle, groups = cfg.cycle_s, self._groups
        lo = -1 if t_prev < 0 else math.floor(t_prev / cycle + _SLOT_EPS)  # (_slot, inlined)
        hi = -1 if t_now < 0 else math.floor(t_now / cycle + _SLOT_EPS)
        key = (lo % groups, min(hi - lo, groups))
        cached = self._due_cache.get(key)
        if cached is None:
            fired = due_sensors(t_prev, t_now, cfg)
            cached = self._due_cache[key] = (fired, bool(fired.any()))
        return cached[0].copy(), cached[1]

    def _compiled_ranges(
        self,
        robot_pose: np.ndarray,
        centres: np.ndarray,
        radii: np.ndarray,
        active: np.ndarray,
        seeds: np.ndarray,
        counter: int,
        fired: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ranges` of fired sensors by the compiled kernel (numba loads on first use)."""
        compiled = _compiled_module()
        if self._noisy:
            seeds = noise.checked_seeds(seeds, counter)  # the errors of the numpy draw
        if self._constants is None:
            cfg = self.config
            self._constants = compiled.sonar_constants(cfg), compiled.layout_angles(cfg)
        radii, active = self._obstacle_arrays(compiled, radii, active)
        out = compiled.sonar_ranges(
            *self._constants, robot_pose, centres, radii, active, np.asarray(seeds), counter,
            fired, ready=True,
        )  # fmt: skip
        return out, fired

    def _obstacle_arrays(
        self, compiled: Any, radii: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's copies of read-only obstacle radii and mask (those of a run's obstacle
        field, which stay as they are), made once and found again by identity; writable ones
        converted (:func:`~mecanav.sensing.compiled.obstacle_arrays`) at every call."""
        if radii.flags.writeable or active.flags.writeable:
            return compiled.obstacle_arrays(radii, active)
        kept = self._obstacles
        if kept is None or kept[0] is not radii or kept[1] is not active:
            kept = self._obstacles = (radii, active, *compiled.obstacle_arrays(radii, active))
        return kept[2], kept[3]
