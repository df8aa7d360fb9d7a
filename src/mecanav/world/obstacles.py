"""Circular obstacles whose motion is closed-form in time, batch-first.

Four kinds of motion, each evaluated exactly at any time t (no integration, no drift):

* static: nothing but a position;
* constant velocity: p(t) = p0 + v0 t;
* waypoint patrol at constant speed along a polyline, either "ping_pong" (back and forth between
  the first and the last waypoint) or "loop" (the polyline closed back to the first waypoint);
* constant acceleration from the initial velocity, v(t) = v0 + a t, until the speed reaches a cap;
  from then on the velocity stays constant.

Static and constant-velocity obstacles are the acceleration formula with a = 0 and no cap.

``ObstacleField.from_specs`` pads the obstacles of N worlds to K = the largest count and stores
every parameter as an (N, K, ...) array. Padding slots have ``active`` False, NaN position and
velocity in :func:`obstacle_states`, and are excluded from clearances and sensor readings by the
``active`` mask (never by their NaN coordinates alone).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from mecanav.bounds import bounded, check_bounds
from mecanav.numerics import is_scalar

KIND_STATIC = 0
KIND_CONSTANT_VELOCITY = 1
KIND_PATROL = 2
KIND_ACCELERATING = 3

PATROLS = ("ping_pong", "loop")
ON_PATH_TOLERANCE_M = 1e-6
"""Largest distance of an explicit start position from its patrol polyline [m]."""

Vec2 = tuple[float, float]


def _finite_pair(name: str, value: Iterable[float]) -> Vec2:
    """A finite (x, y) pair as floats; ValueError naming the field otherwise."""
    try:
        x, y = (float(c) for c in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a pair of numbers (got {value!r})") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name}: must be finite (got {value!r})")
    return (x, y)


def _closest_arc_length(points: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """(arc length of the point of the polyline closest to p, its distance to p)."""
    a, b = points[:-1], points[1:]
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    frac = np.clip(np.einsum("ij,ij->i", p - a, seg) / seg_len**2, 0.0, 1.0)
    dist = np.linalg.norm(a + frac[:, None] * seg - p, axis=1)
    i = int(np.argmin(dist))
    start = float(np.sum(seg_len[:i]))
    return start + float(frac[i] * seg_len[i]), float(dist[i])


@dataclass(frozen=True)
class ObstacleSpec:
    """One circular obstacle and its motion (SI units, world frame).

    The kind follows from the fields given: only ``position_m`` → static; ``velocity_m_s`` →
    constant velocity; ``waypoints_m`` with ``speed_m_s`` → patrol; ``acceleration_m_s2`` (with
    an optional initial ``velocity_m_s`` and ``max_speed_m_s`` cap) → accelerating.

    For a patrol, ``position_m`` (default: the first waypoint) must lie on the polyline; the
    obstacle starts there at t = 0 heading towards the next waypoint of the polyline's order.
    """

    radius_m: float = bounded(interval="(0, 100]", unit="m")
    """Disc radius [m]."""
    position_m: Vec2 | None = bounded(None, "[-10000, 10000]", "m")
    """Position at t = 0 (x, y) [m]."""
    velocity_m_s: Vec2 | None = bounded(None, "[-100, 100]", "m/s")
    """Initial velocity (vx, vy) [m/s]."""
    waypoints_m: tuple[Vec2, ...] | None = bounded(None, "[-10000, 10000]", "m")
    """Patrol polyline (x, y) [m]."""
    speed_m_s: float | None = bounded(None, "(0, 100]", "m/s")
    """Patrol speed [m/s]."""
    patrol: str = "ping_pong"
    """"ping_pong" or "loop"."""
    acceleration_m_s2: Vec2 | None = bounded(None, "[-100, 100]", "m/s^2")
    """Constant acceleration (ax, ay) [m/s²]."""
    max_speed_m_s: float | None = bounded(None, "(0, 100]", "m/s")
    """Speed cap of an accelerating obstacle [m/s]."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"radius_m: must be finite and > 0 (got {self.radius_m!r})")
        if self.patrol not in PATROLS:
            raise ValueError(f"patrol: must be one of {PATROLS} (got {self.patrol!r})")
        self._normalize_pairs()
        check_bounds(self)
        if self.waypoints_m is not None:
            self._check_patrol()
        else:
            self._check_free_motion()

    def _normalize_pairs(self) -> None:
        """Store every point and vector as a tuple of floats (ValueError if not a finite pair)."""
        for name in ("position_m", "velocity_m_s", "acceleration_m_s2"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _finite_pair(name, getattr(self, name)))
        if self.waypoints_m is not None:
            pairs = tuple(_finite_pair("waypoints_m", w) for w in self.waypoints_m)
            object.__setattr__(self, "waypoints_m", pairs)

    def _check_patrol(self) -> None:
        wps = self.waypoints_m
        assert wps is not None
        if len(wps) < 2:
            raise ValueError(f"waypoints_m: needs at least 2 waypoints (got {len(wps)})")
        pts = np.array(wps, dtype=float)
        closed = np.vstack([pts, pts[:1]]) if self.patrol == "loop" else pts
        if np.any(np.all(closed[1:] == closed[:-1], axis=1)):
            raise ValueError(
                "waypoints_m: consecutive waypoints must differ (a loop closes itself, so its "
                f"last waypoint must differ from the first) (got {wps!r})"
            )
        if self.speed_m_s is None:
            raise ValueError("speed_m_s: required with waypoints_m (got None)")
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise ValueError(f"speed_m_s: must be finite and > 0 (got {self.speed_m_s!r})")
        for name in ("velocity_m_s", "acceleration_m_s2", "max_speed_m_s"):
            if getattr(self, name) is not None:
                raise ValueError(
                    f"{name}: not allowed with waypoints_m (got {getattr(self, name)!r})"
                )
        if self.position_m is not None:
            _, dist = _closest_arc_length(closed, np.array(self.position_m, dtype=float))
            if dist > ON_PATH_TOLERANCE_M:
                raise ValueError(
                    f"position_m: must lie on the patrol polyline (got {self.position_m!r}, "
                    f"{dist:.3g} m away)"
                )

    def _check_free_motion(self) -> None:
        if self.position_m is None:
            raise ValueError("position_m: required unless waypoints_m is given (got None)")
        if self.speed_m_s is not None:
            raise ValueError(f"speed_m_s: only allowed with waypoints_m (got {self.speed_m_s!r})")
        if self.max_speed_m_s is None:
            return
        if self.acceleration_m_s2 is None:
            raise ValueError(
                f"max_speed_m_s: only allowed with acceleration_m_s2 (got {self.max_speed_m_s!r})"
            )
        if not self.max_speed_m_s > 0:
            raise ValueError(f"max_speed_m_s: must be > 0 (got {self.max_speed_m_s!r})")
        v0 = math.hypot(*(self.velocity_m_s or (0.0, 0.0)))
        if v0 > self.max_speed_m_s:
            raise ValueError(
                f"max_speed_m_s: must be >= the initial speed {v0:.6g} m/s "
                f"(got {self.max_speed_m_s!r})"
            )

    @property
    def kind(self) -> int:
        """Kind code: KIND_STATIC, KIND_CONSTANT_VELOCITY, KIND_PATROL or KIND_ACCELERATING."""
        if self.waypoints_m is not None:
            return KIND_PATROL
        if self.acceleration_m_s2 is not None:
            return KIND_ACCELERATING
        return KIND_CONSTANT_VELOCITY if self.velocity_m_s is not None else KIND_STATIC


def cap_time_s(velocity_m_s: Vec2, acceleration_m_s2: Vec2, max_speed_m_s: float | None) -> float:
    """First time t >= 0 at which |v0 + a t| = max speed (inf if never or without a cap).

    Solves |a|² t² + 2 (v0·a) t + |v0|² - vmax² = 0 for its non-negative root; with
    |v0| <= vmax the constant term is <= 0, so that root exists whenever a != 0.
    """
    if max_speed_m_s is None:
        return math.inf
    (vx, vy), (ax, ay) = velocity_m_s, acceleration_m_s2
    aa = ax * ax + ay * ay
    if aa == 0.0:
        return math.inf
    b = vx * ax + vy * ay
    c = vx * vx + vy * vy - max_speed_m_s**2
    root = math.sqrt(max(b * b - aa * c, 0.0))
    # Two algebraically equal forms; pick the one without cancellation.
    return -c / (b + root) if b > 0 else (root - b) / aa


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ObstacleField:
    """Obstacles of N worlds padded to K slots; every array is read-only.

    Attributes:
        active: (N, K) bool, False for padding slots.
        radius_m: (N, K) obstacle radii (0 in padding slots).
        kind: (N, K) int8 kind codes (KIND_*; KIND_STATIC in padding slots).
        position_m: (N, K, 2) position at t = 0 of non-patrol obstacles.
        velocity_m_s: (N, K, 2) initial velocity of non-patrol obstacles.
        acceleration_m_s2: (N, K, 2) acceleration of accelerating obstacles (0 otherwise).
        cap_time_s: (N, K) time at which the speed cap is reached (inf if never).
        speed_m_s: (N, K) patrol speed (0 for non-patrol slots).
        loop: (N, K) bool, True for loop patrols, False for ping-pong.
        vertices_m: (N, K, M, 2) patrol polyline vertices, a loop closed by repeating its first
            waypoint; rows beyond the last vertex repeat it.
        arc_m: (N, K, M) cumulative arc length at each vertex, inf beyond the last vertex.
        n_segments: (N, K) number of polyline segments (1 for non-patrol slots).
        path_length_m: (N, K) polyline length (1 for non-patrol slots).
        arc_offset_m: (N, K) arc length of the position at t = 0 along the polyline.
    """

    active: np.ndarray
    radius_m: np.ndarray
    kind: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    cap_time_s: np.ndarray
    speed_m_s: np.ndarray
    loop: np.ndarray
    vertices_m: np.ndarray
    arc_m: np.ndarray
    n_segments: np.ndarray
    path_length_m: np.ndarray
    arc_offset_m: np.ndarray

    @property
    def n_worlds(self) -> int:
        """N, the number of worlds."""
        return int(self.active.shape[0])

    @property
    def n_slots(self) -> int:
        """K, the number of obstacle slots per world."""
        return int(self.active.shape[1])

    @classmethod
    def from_specs(cls, specs_per_world: Sequence[Sequence[ObstacleSpec]]) -> ObstacleField:
        """Pad the obstacle lists of N worlds to K = max count and stack them as arrays.

        Args:
            specs_per_world: For each of the N worlds, its obstacles (possibly none).

        Returns:
            The field; world i's slots 0..len(specs_per_world[i])-1 hold its obstacles in order.
        """
        n = len(specs_per_world)
        k = max((len(w) for w in specs_per_world), default=0)
        m = max((_n_vertices(s) for w in specs_per_world for s in w if s.waypoints_m), default=2)
        a = _empty_arrays(n, k, m)
        for i, world in enumerate(specs_per_world):
            for j, spec in enumerate(world):
                _fill_slot(a, i, j, spec)
        return cls(**{name: _readonly(arr) for name, arr in a.items()})


def _n_vertices(spec: ObstacleSpec) -> int:
    """Number of polyline vertices of a patrol (a loop repeats its first waypoint)."""
    assert spec.waypoints_m is not None
    return len(spec.waypoints_m) + (1 if spec.patrol == "loop" else 0)


def _empty_arrays(n: int, k: int, m: int) -> dict[str, np.ndarray]:
    """Arrays of a field whose slots are all padding."""
    arc = np.full((n, k, m), np.inf)
    arc[..., 0], arc[..., 1] = 0.0, 1.0
    vertices = np.zeros((n, k, m, 2))
    vertices[..., 1:, 0] = 1.0
    return {
        "active": np.zeros((n, k), dtype=bool),
        "radius_m": np.zeros((n, k)),
        "kind": np.full((n, k), KIND_STATIC, dtype=np.int8),
        "position_m": np.zeros((n, k, 2)),
        "velocity_m_s": np.zeros((n, k, 2)),
        "acceleration_m_s2": np.zeros((n, k, 2)),
        "cap_time_s": np.full((n, k), np.inf),
        "speed_m_s": np.zeros((n, k)),
        "loop": np.zeros((n, k), dtype=bool),
        "vertices_m": vertices,
        "arc_m": arc,
        "n_segments": np.ones((n, k), dtype=np.int64),
        "path_length_m": np.ones((n, k)),
        "arc_offset_m": np.zeros((n, k)),
    }


def _fill_slot(a: dict[str, np.ndarray], i: int, j: int, spec: ObstacleSpec) -> None:
    """Write one obstacle's parameters into slot (i, j)."""
    a["active"][i, j] = True
    a["radius_m"][i, j] = spec.radius_m
    a["kind"][i, j] = spec.kind
    if spec.kind == KIND_PATROL:
        _fill_patrol(a, i, j, spec)
        return
    v0 = spec.velocity_m_s or (0.0, 0.0)
    acc = spec.acceleration_m_s2 or (0.0, 0.0)
    assert spec.position_m is not None
    a["position_m"][i, j] = spec.position_m
    a["velocity_m_s"][i, j] = v0
    a["acceleration_m_s2"][i, j] = acc
    a["cap_time_s"][i, j] = cap_time_s(v0, acc, spec.max_speed_m_s)


def _fill_patrol(a: dict[str, np.ndarray], i: int, j: int, spec: ObstacleSpec) -> None:
    """Write a patrol's polyline, arc lengths and start offset into slot (i, j)."""
    assert spec.waypoints_m is not None and spec.speed_m_s is not None
    pts = np.array(spec.waypoints_m, dtype=float)
    if spec.patrol == "loop":
        pts = np.vstack([pts, pts[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    nv = len(pts)
    a["vertices_m"][i, j, :nv] = pts
    a["vertices_m"][i, j, nv:] = pts[-1]
    a["arc_m"][i, j, :nv] = arc
    a["arc_m"][i, j, nv:] = np.inf
    a["n_segments"][i, j] = nv - 1
    a["path_length_m"][i, j] = arc[-1]
    a["speed_m_s"][i, j] = spec.speed_m_s
    a["loop"][i, j] = spec.patrol == "loop"
    if spec.position_m is not None:
        s0, _ = _closest_arc_length(pts, np.array(spec.position_m, dtype=float))
        a["arc_offset_m"][i, j] = s0


def _world_time(t: float | np.ndarray) -> np.ndarray:
    """A time as a 0-d array, or per-world times (N,) as an (N, 1) column against (N, K)."""
    tw = np.asarray(t, dtype=float)
    return tw[:, None] if tw.ndim == 1 else tw


def _ballistic_states(field: ObstacleField, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (N, K, 2) of static, constant-velocity and accelerating kinds."""
    tw = _world_time(t)
    te = np.minimum(tw, field.cap_time_s)[..., None]
    acc, v0 = field.acceleration_m_s2, field.velocity_m_s
    v_end = v0 + acc * te
    pos = field.position_m + v0 * te + 0.5 * acc * te**2 + v_end * (tw[..., None] - te)
    return pos, v_end


def _patrol_states(field: ObstacleField, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (N, K, 2) of patrols; meaningless in non-patrol slots."""
    length = field.path_length_m
    s = field.arc_offset_m + field.speed_m_s * _world_time(t)
    # ping-pong: period 2L, forward on [0, L), backward on [L, 2L); loop: period L.
    s_pp = np.mod(s, 2.0 * length)
    forward = field.loop | (s_pp < length)
    u = np.where(field.loop, np.mod(s, length), np.where(forward, s_pp, 2.0 * length - s_pp))
    arc = field.arc_m
    seg = np.sum(arc[..., 1:] <= u[..., None], axis=-1)
    seg = np.minimum(seg, field.n_segments - 1)[..., None]
    a0 = np.take_along_axis(arc, seg, axis=-1)[..., 0]
    a1 = np.take_along_axis(arc, seg + 1, axis=-1)[..., 0]
    p0 = np.take_along_axis(field.vertices_m, seg[..., None], axis=-2)[..., 0, :]
    p1 = np.take_along_axis(field.vertices_m, seg[..., None] + 1, axis=-2)[..., 0, :]
    seg_len = a1 - a0
    direction = (p1 - p0) / seg_len[..., None]
    pos = p0 + direction * (u - a0)[..., None]
    sign = np.where(forward, 1.0, -1.0)
    return pos, direction * (field.speed_m_s * sign)[..., None]


_COMPILED: list = []
"""The compiled motion, once imported."""


def obstacle_states(
    field: ObstacleField, t: float | np.ndarray, compiled: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Exact obstacle positions and velocities at time t, every world and slot at once.

    Args:
        field: The obstacles of N worlds in K slots.
        t: Time [s], one for every world or (N,) one per world; negative times extrapolate
            (patrols run backwards along their period, accelerating obstacles before t = 0
            are not capped).
        compiled: Evaluate with the numba kernel of :mod:`mecanav.world.compiled` (equal bit
            for bit; numba loads on the first such call) instead of these numpy formulas;
            the kernel takes one time for every world (per-world times use the formulas).

    Returns:
        (positions (N, K, 2) [m], velocities (N, K, 2) [m/s]); NaN in inactive slots.
    """
    if compiled and is_scalar(t):
        if not _COMPILED:  # numba loads only when the compiled motion first runs
            from mecanav.world.compiled import obstacle_states_compiled

            _COMPILED.append(obstacle_states_compiled)
        return _COMPILED[0](field, t)
    pos_b, vel_b = _ballistic_states(field, t)
    pos_p, vel_p = _patrol_states(field, t)
    patrol = (field.kind == KIND_PATROL)[..., None]
    pos = np.where(patrol, pos_p, pos_b)
    vel = np.where(patrol, vel_p, vel_b)
    inactive = ~field.active[..., None]
    return np.where(inactive, np.nan, pos), np.where(inactive, np.nan, vel)


def obstacle_states_at(
    field: ObstacleField, times: list[float], compiled: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`obstacle_states` at each of the times (T,) [s], one for every world: positions
    and velocities (T, N, K, 2), row m equal bit for bit to ``obstacle_states(field,
    times[m], compiled)`` (by the kernel in one call, or by the formulas time after time)."""
    if compiled:
        from mecanav.world.compiled import obstacle_states_at_compiled

        return obstacle_states_at_compiled(field, np.array(times, dtype=float))
    rows = [obstacle_states(field, t) for t in times]
    return np.stack([p for p, _ in rows]), np.stack([v for _, v in rows])


def centre_distances(
    robot_xy: np.ndarray, field: ObstacleField, positions: np.ndarray
) -> np.ndarray:
    """Centre-to-centre distances from each robot to each obstacle.

    Args:
        robot_xy: Robot centres (N, 2) [m].
        field: The obstacles (for the active mask).
        positions: Obstacle centres (N, K, 2) from :func:`obstacle_states`.

    Returns:
        (N, K) distances [m], inf in inactive slots.
    """
    d = np.hypot(positions[..., 0] - robot_xy[:, None, 0], positions[..., 1] - robot_xy[:, None, 1])
    return np.where(field.active, d, np.inf)


def clearance(
    robot_xy: np.ndarray, robot_radius_m: float, field: ObstacleField, positions: np.ndarray
) -> np.ndarray:
    """Edge-to-edge distance from each robot to its nearest active obstacle.

    Args:
        robot_xy: Robot centres (N, 2) [m].
        robot_radius_m: Robot body radius [m].
        field: The obstacles (for radii and the active mask).
        positions: Obstacle centres (N, K, 2) from :func:`obstacle_states`.

    Returns:
        (N,) clearance [m]; negative when overlapping, inf for a world without obstacles.
    """
    gap = centre_distances(robot_xy, field, positions) - field.radius_m - robot_radius_m
    return np.min(gap, axis=1, initial=np.inf)


def _pad_field(field: ObstacleField, k: int, m: int) -> dict[str, np.ndarray]:
    """The arrays of ``field`` padded to K = k slots and m patrol vertices (writable copies)."""
    a = _empty_arrays(field.n_worlds, k, m)
    k0, m0 = field.n_slots, field.vertices_m.shape[2]
    for name, arr in a.items():
        src = getattr(field, name)
        if name == "vertices_m":
            arr[:, :k0, :m0] = src
            arr[:, :k0, m0:] = src[:, :, -1:]
        elif name == "arc_m":
            arr[:, :k0, :m0] = src
            arr[:, :k0, m0:] = np.inf
        else:
            arr[:, :k0] = src
    return a


def splice_rows(field: ObstacleField, rows: np.ndarray, new: ObstacleField) -> ObstacleField:
    """``field`` with worlds ``rows`` replaced by the worlds of ``new`` (in order).

    Both are padded to the larger slot and vertex counts; padding never changes the states of
    the slots that hold obstacles.
    """
    k = max(field.n_slots, new.n_slots)
    m = max(field.vertices_m.shape[2], new.vertices_m.shape[2])
    a, b = _pad_field(field, k, m), _pad_field(new, k, m)
    for name, arr in a.items():
        arr[rows] = b[name]
    return ObstacleField(**{name: _readonly(arr) for name, arr in a.items()})
