"""numba-compiled obstacle motion: :func:`mecanav.world.obstacles.obstacle_states` slot by slot.

The numpy function is the reference. The kernel repeats its arithmetic operation for
operation (the same operands in the same order, no fused multiply-add, no fast-math), one
slot after another, so the two agree bit for bit; it evaluates only the formula of each
slot's own kind (the reference evaluates both and keeps one) and nothing for inactive slots.
For one world the numpy version's cost is a few dozen array calls per tick; this is one call.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from mecanav.world.obstacles import KIND_PATROL, ObstacleField


@numba.njit(cache=True)
def _patrol(f, i, j, t, pos, vel):  # pragma: no cover - compiled
    """Position and velocity of the patrol in slot (i, j) at time t into pos, vel (2,)."""
    (_, _, _, _, _, _, _, speed, loop, vertices, arc, n_segments, length, arc_offset) = f
    big = length[i, j]
    s = arc_offset[i, j] + speed[i, j] * t
    s_pp = s % (2.0 * big)
    forward = loop[i, j] or s_pp < big
    if loop[i, j]:
        u = s % big
    elif forward:
        u = s_pp
    else:
        u = 2.0 * big - s_pp
    seg = 0
    for m in range(1, arc.shape[2]):
        if arc[i, j, m] <= u:
            seg += 1
    seg = min(seg, n_segments[i, j] - 1)
    a0, a1 = arc[i, j, seg], arc[i, j, seg + 1]
    seg_len = a1 - a0
    sign = 1.0 if forward else -1.0
    for c in range(2):
        p0, p1 = vertices[i, j, seg, c], vertices[i, j, seg + 1, c]
        direction = (p1 - p0) / seg_len
        pos[c] = p0 + direction * (u - a0)
        vel[c] = direction * (speed[i, j] * sign)


@numba.njit(cache=True)
def _into(f, t, pos, vel):  # pragma: no cover - compiled
    """Positions and velocities (N, K, 2) at time t of the field's arrays ``f`` written into
    pos, vel; NaN in inactive slots."""
    active, kind, position, velocity, acceleration, cap_time = f[0], f[1], f[2], f[3], f[4], f[5]
    n, k = active.shape
    for i in range(n):
        for j in range(k):
            if not active[i, j]:
                pos[i, j, 0] = pos[i, j, 1] = vel[i, j, 0] = vel[i, j, 1] = np.nan
            elif kind[i, j] == KIND_PATROL:
                _patrol(f, i, j, t, pos[i, j], vel[i, j])
            else:
                cap = cap_time[i, j]
                te = t if t <= cap else cap  # np.minimum(t, cap): a NaN cap propagates
                for c in range(2):
                    acc, v0 = acceleration[i, j, c], velocity[i, j, c]
                    v_end = v0 + acc * te
                    pos[i, j, c] = (
                        position[i, j, c] + v0 * te + 0.5 * acc * te**2 + v_end * (t - te)
                    )
                    vel[i, j, c] = v_end


@numba.njit(cache=True)
def states(f, t):  # pragma: no cover - compiled
    """Positions and velocities (N, K, 2) at time t of the field's arrays ``f`` (see
    :func:`field_arrays`); NaN in inactive slots."""
    n, k = f[0].shape
    pos = np.empty((n, k, 2))
    vel = np.empty((n, k, 2))
    _into(f, t, pos, vel)
    return pos, vel


@numba.njit(cache=True)
def states_at(f, ts):  # pragma: no cover - compiled
    """:func:`states` at each time of ``ts`` (T,): positions and velocities (T, N, K, 2)."""
    n, k = f[0].shape
    pos = np.empty((len(ts), n, k, 2))
    vel = np.empty((len(ts), n, k, 2))
    for m in range(len(ts)):
        _into(f, ts[m], pos[m], vel[m])
    return pos, vel


def _c(x: np.ndarray, dtype: type) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=dtype)


def field_arrays(field: ObstacleField) -> tuple[np.ndarray, ...]:
    """The field's arrays in the kernel's order and types (C-contiguous; copied only if not)."""
    return (
        _c(field.active, np.bool_), _c(field.kind, np.int64), _c(field.position_m, np.float64),
        _c(field.velocity_m_s, np.float64), _c(field.acceleration_m_s2, np.float64),
        _c(field.cap_time_s, np.float64), _c(field.radius_m, np.float64),
        _c(field.speed_m_s, np.float64), _c(field.loop, np.bool_),
        _c(field.vertices_m, np.float64), _c(field.arc_m, np.float64),
        _c(field.n_segments, np.int64), _c(field.path_length_m, np.float64),
        _c(field.arc_offset_m, np.float64),
    )  # fmt: skip


_ARRAYS: dict[int, tuple[ObstacleField, tuple[np.ndarray, ...]]] = {}
"""The kernel's arrays of the fields seen last, by id (the field is kept, so the id is its)."""


def obstacle_states_compiled(field: ObstacleField, t: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mecanav.world.obstacles.obstacle_states` through the kernel (equal bit for bit)."""
    held = _ARRAYS.get(id(field))
    if held is None or held[0] is not field:
        if len(_ARRAYS) > 8:
            _ARRAYS.clear()
        held = _ARRAYS[id(field)] = (field, field_arrays(field))
    return states(held[1], float(t))


def obstacle_states_at_compiled(
    field: ObstacleField, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`obstacle_states_compiled` at each time of ``times`` (T,) [s], in one call:
    (positions, velocities) (T, N, K, 2), row m equal bit for bit to the call at times[m]."""
    held = _ARRAYS.get(id(field))
    if held is None or held[0] is not field:
        if len(_ARRAYS) > 8:
            _ARRAYS.clear()
        held = _ARRAYS[id(field)] = (field, field_arrays(field))
    return states_at(held[1], np.ascontiguousarray(times, dtype=np.float64))


def warm() -> float:
    """Compile (or load from the disk cache) the obstacle kernel; returns the seconds it took."""
    from mecanav.world.obstacles import ObstacleSpec

    t0 = time.perf_counter()
    specs = [[ObstacleSpec(radius_m=0.15, waypoints_m=((0.0, 0.0), (1.0, 0.0)), speed_m_s=0.2)]]
    field = ObstacleField.from_specs(specs)
    obstacle_states_compiled(field, 1.0)
    obstacle_states_at_compiled(field, np.array([0.0, 1.0]))
    return time.perf_counter() - t0
