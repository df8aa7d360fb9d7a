"""Pure functions over a recorded run (one world, N = 1, cut at its arrival)."""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.sim.recording import Recording


def path_length(xy: np.ndarray) -> float:
    """Length of a travelled polyline (M, 2) [m] (Eq. 21)."""
    if len(xy) < 2:
        return 0.0
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def resample_by_length(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """Points every ``spacing_m`` of arc length along a polyline (M, 2), ends included."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return xy[:1]
    grid = np.append(np.arange(0.0, s[-1], spacing_m), s[-1])
    return np.column_stack([np.interp(grid, s, xy[:, 0]), np.interp(grid, s, xy[:, 1])])


def smoothness(xy: np.ndarray, spacing_m: float = 0.01) -> float:
    """Sum of |heading change| along a travelled path [rad].

    The path is resampled every ``spacing_m`` of arc length first, so that millimetre jitter
    and standing still do not count as turning.
    """
    pts = resample_by_length(xy, spacing_m)
    if len(pts) < 3:
        return 0.0
    d = np.diff(pts, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    return float(np.abs(wrap_angle(np.diff(heading))).sum())


def clearances(rec: Recording) -> np.ndarray | None:
    """Edge-to-edge distance from the robot to the nearest obstacle at each tick (T,), or None."""
    obs = rec.channels.get("obstacles")
    if obs is None or obs.shape[2] == 0:
        return None
    xy = rec.channels["state"][:, 0, :2]
    radius = np.asarray(rec.meta["obstacle_radius_m"])[0]
    active = np.asarray(rec.meta["obstacle_active"])[0]
    if not active.any():
        return None
    d = np.hypot(*(obs[:, 0] - xy[:, None, :]).transpose(2, 0, 1))
    edge = d - radius[None, :] - rec.meta["robot_radius_m"]
    edge = np.where(active[None, :], edge, np.inf)
    return edge.min(axis=1)


def contact_episodes(clear: np.ndarray | None) -> int:
    """Number of separate contact episodes (runs of ticks with clearance < 0)."""
    if clear is None:
        return 0
    hit = clear < 0
    return int(np.count_nonzero(hit[1:] & ~hit[:-1]) + int(hit[0]))


def tracking_errors(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Position error norm (T,) [m] and wrapped heading error (T,) [rad] against the reference."""
    st, ref = rec.channels["state"][:, 0], rec.channels["ref"][:, 0]
    pos = np.hypot(st[:, 0] - ref[:, 0], st[:, 1] - ref[:, 1])
    return pos, wrap_angle(st[:, 2] - ref[:, 2])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else 0.0


def summarize(rec: Recording) -> dict[str, Any]:
    """The summary of one world's run (the fields of summary.json)."""
    if rec.n_worlds != 1:
        raise ValueError("summarize: expects one world; use rec.world(i)")
    xy = rec.channels["state"][:, 0, :2]
    pos_err, head_err = tracking_errors(rec)
    clear = clearances(rec)
    reached = bool(rec.reached_goal[0])
    end = int(rec.arrival_index[0])
    return {
        "name": _first(rec.meta.get("name")),
        "seed": int(_first(rec.meta.get("seed", 0))),
        "reached_goal": reached,
        "collided": bool(clear is not None and np.any(clear < 0)),
        "collisions": contact_episodes(clear),
        "min_clearance_m": None if clear is None else float(clear.min()),
        "path_length_m": path_length(xy),
        "duration_s": float(rec.t[end]),
        "reference_length_m": float(rec.meta["reference_length_m"]),
        "reference_duration_s": float(rec.meta["reference_duration_s"]),
        "tracking_error_rms_m": _rms(pos_err),
        "tracking_error_max_m": float(pos_err.max()),
        "heading_error_rms_rad": _rms(head_err),
        "smoothness_rad": smoothness(xy),
        "sim_steps": int(rec.meta["sim_steps"]),
        "wall_time_s": float(rec.meta["wall_time_s"]),
    }


def _first(value: Any) -> Any:
    if isinstance(value, list | tuple | np.ndarray):
        return value[0]
    return value


def deviation_from_polyline(xy: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance (M,) from each point of ``xy`` (M, 2) to the polyline ``points`` (P, 2) [m]."""
    a, b = points[:-1], points[1:]
    d = b - a
    rel = xy[:, None, :] - a[None]
    u = np.clip(np.einsum("mkj,kj->mk", rel, d) / np.sum(d * d, axis=1), 0.0, 1.0)
    proj = a[None] + u[..., None] * d[None]
    return np.min(np.linalg.norm(xy[:, None, :] - proj, axis=2), axis=1)
