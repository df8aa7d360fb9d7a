"""Obstacle centres and their uncertainty from sonar ranges (paper Section 4, Eq. 20).

A sonar reports only the distance to the nearest obstacle surface inside its cone. Following
the paper, a reading of range r from a sensor at position s with axis u places the obstacle
centre on the axis at ``s + (r + R_ob) u``: the distance is right when the centre lies inside
the cone, the bearing is known only to within the cone. The measurement covariance of that
point is therefore thin along the beam (range noise σ_r) and wide across it: with the true
bearing uniform over ±fov/2 the bearing standard deviation is σ_b = (fov/2)/√3, i.e.
(r + R_ob) σ_b across the beam.

Shapes: N worlds, S sensors. ``layout`` is a sonar layout (``mount_angle_rad``,
``pointing_angle_rad``, ``mount_radius_m``), see :class:`mecanav.sensing.sonar.SonarLayout`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mecanav.sensing.sonar import sensor_poses


def cone_bearing_std(fov_rad: float) -> float:
    """Bearing standard deviation [rad] of a target uniform over a cone of full angle fov_rad."""
    return 0.5 * fov_rad / math.sqrt(3.0)


def disc_bearing_std(fov_rad: float, ranges: np.ndarray, obstacle_radius_m: float) -> np.ndarray:
    """Bearing standard deviation [rad] of the centre of a disc seen in a cone.

    A disc of radius R_ob echoes while its centre's bearing is within fov/2 + asin(R_ob / d),
    d = range + R_ob, of the axis; uniform over that interval: σ = (fov/2 + asin(R_ob/d))/√3.

    Args:
        fov_rad: Full cone angle [rad].
        ranges: Ranges [m], any shape.
        obstacle_radius_m: Disc radius R_ob [m].

    Returns:
        Standard deviations [rad], the shape of ``ranges``.
    """
    d = np.asarray(ranges, dtype=float) + obstacle_radius_m
    half = 0.5 * fov_rad + np.arcsin(np.clip(obstacle_radius_m / d, 0.0, 1.0))
    return half / math.sqrt(3.0)


def detection_centres(
    ranges: np.ndarray, pose: np.ndarray, layout: Any, obstacle_radius_m: float
) -> np.ndarray:
    """Obstacle centres placed on the sensor axes at range + obstacle radius.

    Args:
        ranges: (N, S) ranges [m] from each sensor's mount point, NaN for no echo.
        pose: (N, 3) robot pose (x, y, theta) in the world.
        layout: Sonar layout of the S sensors.
        obstacle_radius_m: Known obstacle radius R_ob [m].

    Returns:
        (N, S, 2) centres in the world frame [m], NaN where there is no echo.
    """
    poses = sensor_poses(layout, np.asarray(pose, dtype=float))
    dist = np.asarray(ranges, dtype=float) + obstacle_radius_m
    x = poses[..., 0] + dist * np.cos(poses[..., 2])
    y = poses[..., 1] + dist * np.sin(poses[..., 2])
    return np.stack([x, y], axis=-1)


def detection_covariance(
    ranges: np.ndarray,
    pose: np.ndarray,
    layout: Any,
    obstacle_radius_m: float,
    range_std_m: np.ndarray | float,
    bearing_std_rad: float,
) -> np.ndarray:
    """World-frame covariance of the centres of :func:`detection_centres`.

    In the beam frame the covariance is diag(σ_r², ((r + R_ob) σ_b)²); it is rotated by the
    world heading ψ of the sensor axis: C = Rot(ψ) diag(...) Rot(ψ)ᵀ.

    Args:
        ranges: (N, S) ranges [m], NaN for no echo.
        pose: (N, 3) robot pose (x, y, theta) in the world.
        layout: Sonar layout of the S sensors.
        obstacle_radius_m: Known obstacle radius R_ob [m].
        range_std_m: Range standard deviation σ_r [m], scalar or broadcastable to (N, S).
        bearing_std_rad: Bearing standard deviation σ_b [rad], scalar (e.g.
            :func:`cone_bearing_std`) or broadcastable to (N, S) (e.g. :func:`disc_bearing_std`).

    Returns:
        (N, S, 2, 2) covariances [m²], NaN where there is no echo.
    """
    poses = sensor_poses(layout, np.asarray(pose, dtype=float))
    r = np.asarray(ranges, dtype=float)
    var_along = np.broadcast_to(np.asarray(range_std_m, dtype=float) ** 2, r.shape)
    var_across = ((r + obstacle_radius_m) * bearing_std_rad) ** 2
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    cov = np.empty((*r.shape, 2, 2))
    cov[..., 0, 0] = c * c * var_along + s * s * var_across
    cov[..., 1, 1] = s * s * var_along + c * c * var_across
    cov[..., 0, 1] = c * s * (var_along - var_across)
    cov[..., 1, 0] = cov[..., 0, 1]
    return np.where(np.isnan(r)[..., None, None], np.nan, cov)


def centre_distance(robot_xy: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Robot-to-obstacle centre distance of Eq. 20, d = |(X0, Y0) - (X_ob, Y_ob)|.

    Args:
        robot_xy: (N, 2) robot centre [m].
        centres: (N, ..., 2) obstacle centres [m].

    Returns:
        (N, ...) distances [m].
    """
    xy = np.asarray(robot_xy, dtype=float)
    c = np.asarray(centres, dtype=float)
    delta = c - xy.reshape(xy.shape[0], *([1] * (c.ndim - 2)), 2)
    return np.hypot(delta[..., 0], delta[..., 1])


def _edge_hit(
    rel: np.ndarray, edge: np.ndarray, radius_m: float, min_depth_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """First hit t of the ray t·edge with a disc at ``rel``, and ∂t/∂rel; t = inf if none.

    With b = rel·e and depth q = sqrt(b² - |rel|² + R²): t = b - q and ∂t/∂rel = e - (b e - rel)/q.
    The depth in the gradient is floored at ``min_depth_m``, whose slope tends to infinity at
    a grazing hit.
    """
    b = np.einsum("...i,...i->...", rel, edge)
    q2 = b * b - np.einsum("...i,...i->...", rel, rel) + radius_m**2
    hit = (q2 >= 0.0) & (b > 0.0)
    q = np.sqrt(np.where(hit, q2, 0.0))
    grad = edge - (b[..., None] * edge - rel) / np.maximum(q, min_depth_m)[..., None]
    return np.where(hit, b - q, np.inf), grad


def cone_range(
    sensor_pose: np.ndarray,
    centre_m: np.ndarray,
    obstacle_radius_m: float,
    fov_rad: float,
    min_depth_frac: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """Range a cone sonar would report for a disc, and its gradient w.r.t. the disc centre.

    The cone model of :func:`mecanav.sensing.sonar.exact_ranges`: the distance from the apex to
    the nearest point of the disc inside the cone, d - R_ob when the centre direction is inside,
    else the nearer edge-ray hit. Near the edges the range grows steeply as the centre moves
    outward, which is what makes the lateral position observable from ranges alone.

    Args:
        sensor_pose: (..., 3) sensor (x, y, axis heading) in the world.
        centre_m: (..., 2) disc centre [m].
        obstacle_radius_m: Disc radius R_ob [m].
        fov_rad: Full cone angle [rad].
        min_depth_frac: Floor of the edge-hit depth in the gradient, as a fraction of R_ob.

    Returns:
        (range (...) [m], NaN where the disc misses the cone; gradient (..., 2), NaN there too).
    """
    rel = centre_m - sensor_pose[..., :2]
    heading = sensor_pose[..., 2]
    axis = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    d = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-9)
    inside = np.einsum("...i,...i->...", rel, axis) >= d * math.cos(0.5 * fov_rad)
    min_depth = min_depth_frac * obstacle_radius_m
    hits = []
    for sign in (1.0, -1.0):
        edge_heading = heading + sign * 0.5 * fov_rad
        edge = np.stack([np.cos(edge_heading), np.sin(edge_heading)], axis=-1)
        hits.append(_edge_hit(rel, edge, obstacle_radius_m, min_depth))
    first = hits[0][0] <= hits[1][0]
    t_edge = np.where(first, hits[0][0], hits[1][0])
    g_edge = np.where(first[..., None], hits[0][1], hits[1][1])
    rng = np.where(inside, d - obstacle_radius_m, t_edge)
    grad = np.where(inside[..., None], rel / d[..., None], g_edge)
    missed = ~np.isfinite(rng)
    return np.where(missed, np.nan, rng), np.where(missed[..., None], np.nan, grad)


def cone_edge_offset(
    sensor_pose: np.ndarray, centre_m: np.ndarray, fov_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """Outward distance of a point from the nearer-to-leave edge line of a cone, and its normal.

    For each edge line (through the apex along axis heading ± fov/2) the signed distance of the
    point to its outer side is o = n·(c - apex), n the outward unit normal; the larger of the
    two is returned. A disc of radius R_ob in front of the apex misses the cone when o > R_ob.

    Args:
        sensor_pose: (..., 3) sensor (x, y, axis heading) in the world.
        centre_m: (..., 2) point, e.g. a disc centre [m].
        fov_rad: Full cone angle [rad].

    Returns:
        (offset (...) [m], outward normal (..., 2), the gradient of the offset w.r.t. the point).
    """
    rel = centre_m - sensor_pose[..., :2]
    heading = sensor_pose[..., 2]
    half = 0.5 * fov_rad
    # Left edge heading + half, outward normal pointing left of it; right edge mirrored.
    n_left = np.stack([-np.sin(heading + half), np.cos(heading + half)], axis=-1)
    n_right = np.stack([np.sin(heading - half), -np.cos(heading - half)], axis=-1)
    o_left = np.einsum("...i,...i->...", rel, n_left)
    o_right = np.einsum("...i,...i->...", rel, n_right)
    left = o_left >= o_right
    return np.where(left, o_left, o_right), np.where(left[..., None], n_left, n_right)
