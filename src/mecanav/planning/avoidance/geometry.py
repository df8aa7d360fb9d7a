"""Pure geometry of the priority avoidance: predicted motions, closest approaches, sonar echoes.

Everything here is a function of arrays (a leading world axis N, or a compact axis of the
(world, object) pairs that exist) and returns new arrays; nothing keeps state. The planner
(planning/avoidance/priority.py) holds the mode machine and calls these.

Two ways to predict a candidate motion over the horizon:

* straight: the robot and every object at constant velocity, so the closest approach has a
  closed form (:func:`closest_straight`);
* along the path: the robot's rollout follows the path reference at the candidate's own progress
  rate with its own sideways offset, so it turns with the path at its corners
  (:func:`rollouts`); it is a polyline of ``M`` samples, and :func:`closest_along` finds the
  exact closest approach to a constant-velocity object on every piece.

Only (world, object) pairs whose object is usable are evaluated: the callers compact them first
(:func:`pairs`), so the work is proportional to what the sonars see, not to the table capacity.
"""

from __future__ import annotations

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.planning.avoidance.base import path_direction
from mecanav.planning.reference import TimedPolyline
from mecanav.types import Reference


def frame(sample: Reference, tangent: bool) -> tuple[np.ndarray, np.ndarray]:
    """Path direction u and its left normal n (K, 2) of reference samples (K, 3 each).

    With the heading along the path (``tangent``) the frame turns with the smooth desired
    heading, so an offset from the path swings round a corner gently instead of jumping;
    otherwise it is the direction of the reference velocity.
    """
    th = sample.pose[:, 2]
    u = (
        np.column_stack([np.cos(th), np.sin(th)])
        if tangent
        else path_direction(sample.velocity, th)
    )
    return u, np.column_stack([-u[:, 1], u[:, 0]])


def velocity_std(covariance: np.ndarray) -> np.ndarray:
    """(N, T) RMS standard deviation of a track's velocity from its (x, y, vx, vy) covariance;
    0 where the tracker keeps no covariance."""
    var = covariance[..., 2, 2] + covariance[..., 3, 3]
    return np.sqrt(np.nan_to_num(np.maximum(var, 0.0) / 2.0, nan=0.0))


def surely_moving(
    tracks: object, static_speed_m_s: float, moving_k: float, max_speed_m_s: float = np.inf
) -> np.ndarray:
    """(N, T) bool: the tracks at least ``static_speed_m_s`` and ``moving_k`` times their
    velocity's RMS standard deviation (:func:`velocity_std`) fast, and at most
    ``max_speed_m_s`` [m/s]."""
    speed = np.nan_to_num(np.hypot(*np.moveaxis(tracks.velocity_m_s, -1, 0)))
    sure = moving_k * velocity_std(tracks.covariance)
    return (speed >= np.maximum(static_speed_m_s, sure)) & (speed <= max_speed_m_s)


def pairs(valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (world, object) pairs that exist in a (N, O) mask.

    Returns:
        active: (A,) worlds with at least one object, ascending;
        row: (P,) index into ``active`` of each pair's world;
        world: (P,) each pair's world;
        obj: (P,) each pair's object column.
    """
    world, obj = np.nonzero(valid)
    active, row = np.unique(world, return_inverse=True)
    return active, row.reshape(-1), world, obj


def closest_straight(
    p: np.ndarray, v: np.ndarray, pos: np.ndarray, vel: np.ndarray, horizon_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Closest centre distance over the horizon and its time, robot and object at constant
    velocity: robot positions p (P, 2) with velocities v (P, V, 2) against objects at pos (P, 2)
    moving at vel (P, 2); (P, V) each."""
    dp = (p - pos)[:, None, :]
    dv = v - vel[:, None, :]
    dv2 = np.sum(dv * dv, axis=-1)
    t_star = np.clip(-np.sum(dp * dv, axis=-1) / np.maximum(dv2, 1e-12), 0.0, horizon_s)
    gap = dp + dv * t_star[..., None]
    return np.hypot(gap[..., 0], gap[..., 1]), t_star


def closest_along(
    robot: np.ndarray, pos: np.ndarray, vel: np.ndarray, ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest centre distance and its time (P, V) between piecewise-linear robot rollouts
    (P, V, M, 2), sampled at times ts (M,), and constant-velocity objects pos, vel (P, 2) each,
    exact on every piece (both move linearly between two samples)."""
    obj = pos[:, None, :] + vel[:, None, :] * ts[:, None]
    d = robot - obj[:, None, :, :]
    d0, dd = d[..., :-1, :], np.diff(d, axis=-2)
    dd2 = np.sum(dd * dd, axis=-1)
    frac = np.clip(-np.sum(d0 * dd, axis=-1) / np.maximum(dd2, 1e-12), 0.0, 1.0)
    gap = d0 + dd * frac[..., None]
    dist = np.hypot(gap[..., 0], gap[..., 1])
    k = np.argmin(dist, axis=-1)
    closest = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]
    when = (k + np.take_along_axis(frac, k[..., None], axis=-1)[..., 0]) * (ts[1] - ts[0])
    return closest, when


def rollouts(
    reference: TimedPolyline,
    ts: np.ndarray,
    p: np.ndarray,
    progress_s: np.ndarray,
    offset_m: np.ndarray,
    rates: np.ndarray,
    group: np.ndarray,
    lateral_m_s: np.ndarray,
    return_speed_m_s: float,
    return_option: int,
) -> np.ndarray:
    """Robot positions (A, V, M, 2) over the horizon for every option, following the path.

    Option v moves along the path at the progress rate ``rates[:, g[v]]`` of its group and
    sideways at ``lateral_m_s[:, v]`` (the offset growing linearly), except ``return_option``,
    whose offset shrinks toward the path at ``return_speed_m_s``. The reference is sampled at
    the option's own progress, so a prediction turns with the path at its corners; it is
    shifted to start at the robot's position ``p`` (A, 2). Options of one group share one rate
    and so one set of reference samples: the reference is sampled once per distinct rate.

    Args:
        reference: The path reference.
        ts: (M,) sample times of the horizon [s], ts[0] = 0.
        p: (A, 2) robot positions [m].
        progress_s: (A,) progress time on the reference [s].
        offset_m: (A,) current offset from the path, + to its left [m].
        rates: (A, G) the distinct progress rates.
        group: (V,) index into the G rates of each option.
        lateral_m_s: (A, V) sideways speed of each option [m/s].
        return_speed_m_s: Sideways speed of the way back [m/s].
        return_option: Index of the option that returns to the path.
    """
    a = len(progress_s)
    tau = np.clip(progress_s[:, None, None] + rates[..., None] * ts, 0.0, reference.duration_s)
    sample = reference.sample(tau.ravel())
    _, normal = frame(sample, reference.heading == "tangent")
    shape = (a, rates.shape[1], len(ts), 2)
    path_xy = sample.pose[:, :2].reshape(shape)[:, group]
    normal = normal.reshape(shape)[:, group]
    offset = offset_m[:, None, None] + lateral_m_s[..., None] * ts
    offset[:, return_option] = np.sign(offset_m)[:, None] * np.maximum(
        np.abs(offset_m)[:, None] - return_speed_m_s * ts, 0.0
    )
    xy = path_xy + offset[..., None] * normal
    return xy - xy[:, :, :1] + p[:, None, None, :]


def clear(
    closest: np.ndarray, now: np.ndarray, valid: np.ndarray, need_m: np.ndarray
) -> np.ndarray:
    """(N, V) bool: over the horizon, no valid object (N, O) comes closer than its distance
    ``need_m`` (O,) (or, already inside it, than it is now less 1 cm); closest is (N, V, O)."""
    need = np.minimum(need_m, now - 0.01)[:, None, :]
    return np.all((closest >= need) | ~valid[:, None, :], axis=2)


def echo_points(
    sensors: np.ndarray, ranges: np.ndarray, range_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Each sonar's latest echo as a point on its axis (N, S, 2), and which are near (N, S).

    Args:
        sensors: (N, S, 3) world pose of each sensor (x, y, axis heading).
        ranges: (N, S) latest range of each sensor [m], NaN for no echo.
        range_m: Echoes at this range or farther are not near [m].

    The point is where the echo's surface lies if the obstacle is on the cone's axis; the point
    of an echo that is not near is the sensor itself.
    """
    near = np.where(np.isnan(ranges), False, ranges < range_m)
    r = np.where(near, ranges, 0.0)
    pts = sensors[..., :2] + r[..., None] * np.stack(
        [np.cos(sensors[..., 2]), np.sin(sensors[..., 2])], axis=-1
    )
    return pts, near


def echo_free(
    pointing_rad: np.ndarray,
    theta: np.ndarray,
    ranges: np.ndarray,
    velocities: np.ndarray,
    margin_m: float,
    cone_rad: float,
) -> np.ndarray:
    """(N, V) bool: no sonar echo closer than ``margin_m`` within ``cone_rad`` of each motion
    direction (N, V, 2) (standing still is never blocked); theta (N,) robot headings."""
    heading = np.arctan2(velocities[..., 1], velocities[..., 0]) - theta[:, None]
    near = np.where(np.isnan(ranges), False, ranges < margin_m)
    inside = np.abs(wrap_angle(pointing_rad[None, None, :] - heading[..., None])) <= cone_rad
    moving = np.hypot(velocities[..., 0], velocities[..., 1]) > 1e-9
    return ~(np.any(inside & near[:, None, :], axis=2) & moving)


def held_order(
    order: np.ndarray, offset_m: np.ndarray, engaged: np.ndarray, hold_m: float
) -> np.ndarray:
    """(N,) the ORDER_KEYS index whose side :func:`path_side` keeps: a world's order where it
    is engaged (N,) and its offset (N,) [m] is at least ``hold_m`` out on that order's side
    (odd orders pass on the left, even on the right), else -1."""
    out = np.where(order % 2 == 1, offset_m, -offset_m)
    return np.where(engaged & (out >= hold_m), order, -1)


def path_side(
    points: np.ndarray, xy: np.ndarray, held: np.ndarray | None = None, hold_m: float = 0.0
) -> np.ndarray:
    """(N,) +1 where xy (N, 2) lies left of the path polyline points (P, 2) at its nearest
    segment, -1 right (an obstacle's side of the path, whatever way the robot faces).

    ``held`` (N,) is the ORDER_KEYS index a world already avoids with (-1: none): a side-based
    order (index 2 and up: even left, odd right) keeps its side where xy lies less than
    ``hold_m`` [m] from the path."""
    a, d = points[:-1], np.diff(points, axis=0)
    rel = xy[:, None, :] - a[None]
    t = np.clip(np.sum(rel * d, axis=2) / np.sum(d * d, axis=1), 0.0, 1.0)
    gap = rel - t[..., None] * d
    dist = np.hypot(gap[..., 0], gap[..., 1])
    k = np.argmin(dist, axis=1)
    rows = np.arange(len(xy))
    cross = d[k, 0] * rel[rows, k, 1] - d[k, 1] * rel[rows, k, 0]
    side = np.where(cross > 0, 1.0, -1.0)
    if held is None:
        return side
    keep = (held >= 2) & (dist[rows, k] < hold_m)
    return np.where(keep, np.where(held % 2 == 0, 1.0, -1.0), side)


def largest_std(covariance: np.ndarray, first: int) -> np.ndarray:
    """(...) standard deviation along the most uncertain direction of the 2x2 block of the
    (..., 4, 4) (x, y, vx, vy) covariance that starts at index ``first`` (0: position [m],
    2: velocity [m/s]): the square root of the block's larger eigenvalue; 0 where the
    tracker keeps no covariance (NaN)."""
    a = covariance[..., first, first]
    b = 0.5 * (covariance[..., first, first + 1] + covariance[..., first + 1, first])
    c = covariance[..., first + 1, first + 1]
    half_gap = np.sqrt(0.25 * (a - c) ** 2 + b**2)
    top = 0.5 * (a + c) + half_gap
    return np.sqrt(np.nan_to_num(np.maximum(top, 0.0), nan=0.0))
