"""Obstacle centres and their uncertainty from sonar ranges (paper Section 4, Eq. 20).

A sonar reports only the distance to the nearest obstacle surface inside its cone. Following
the paper, a reading of range r from a sensor at position s with axis u places the obstacle
centre on the axis at ``s + (r + R_ob) u``: the distance is right when the centre lies inside
the cone, the bearing is known only to within the cone. The measurement covariance of that
point is therefore thin along the beam (range noise σ_r) and wide across it: with the true
bearing uniform over ±fov/2 the bearing standard deviation is σ_b = (fov/2)/√3, i.e.
(r + R_ob) σ_b across the beam.

Shapes: N worlds, S sensors. ``layout`` is a :class:`mecanav.sensing.layout.SonarLayout`:
sensor i sits at radius ``mount_radius_m`` and body bearing ``mount_angle_rad[i]`` and points
along body heading ``pointing_angle_rad[i]``.

The cone model (:func:`cone_range`, :func:`cone_edge_offset`) is that of
:func:`mecanav.sensing.sonar.exact_ranges`, written for one disc with its gradient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.sensing.layout import SonarLayout


def sensor_frames(
    layout: SonarLayout, pose: np.ndarray, sensor_major: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Sensor mount points and unit axes in the world, without per-sensor trigonometry.

    The same poses as :func:`mecanav.sensing.sonar.sensor_poses`, from cos θ and sin θ of the
    robot headings and the constant body-frame mount and pointing directions (angle addition).

    Args:
        layout: Sonar layout of the S sensors.
        pose: (N, 3) robot pose (x, y, theta) in the world.
        sensor_major: Return (S, N, 2) arrays instead of (N, S, 2), so that one sensor's rows
            are contiguous.

    Returns:
        (positions (N, S, 2) [m], unit axes (N, S, 2)), or (S, N, 2) each.
    """
    x, y, ux, uy = sensor_frame_components(layout, pose)
    xy, axis = np.stack([x, y], axis=-1), np.stack([ux, uy], axis=-1)
    if sensor_major:
        return xy, axis
    return np.swapaxes(xy, 0, 1), np.swapaxes(axis, 0, 1)


def sensor_frame_components(
    layout: SonarLayout, pose: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`sensor_frames` as components: (x, y, ux, uy), (S, N) each."""
    mount = np.asarray(layout.mount_angle_rad, dtype=float)[:, None]
    point = np.asarray(layout.pointing_angle_rad, dtype=float)[:, None]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    rad = layout.mount_radius_m
    mx, my = rad * np.cos(mount), rad * np.sin(mount)
    px, py = np.cos(point), np.sin(point)
    x = pose[:, 0] + c * mx - s * my
    y = pose[:, 1] + s * mx + c * my
    return x, y, c * px - s * py, s * px + c * py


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
    ranges: np.ndarray, pose: np.ndarray, layout: SonarLayout, obstacle_radius_m: float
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
    xy, axis = sensor_frames(layout, np.asarray(pose, dtype=float))
    dist = np.asarray(ranges, dtype=float) + obstacle_radius_m
    return xy + dist[..., None] * axis


def detection_covariance(
    ranges: np.ndarray,
    pose: np.ndarray,
    layout: SonarLayout,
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
    _, axis = sensor_frames(layout, np.asarray(pose, dtype=float))
    r = np.asarray(ranges, dtype=float)
    var_along = np.asarray(range_std_m, dtype=float) ** 2
    var_across = ((r + obstacle_radius_m) * bearing_std_rad) ** 2
    return beam_covariance(None, var_along, var_across, axis)


def beam_covariance(
    heading: np.ndarray | None,
    var_along: np.ndarray | float,
    var_across: np.ndarray,
    axis: np.ndarray | None = None,
) -> np.ndarray:
    """World covariance Rot(ψ) diag(var_along, var_across) Rot(ψ)ᵀ of beams at headings ψ.

    Args:
        heading: (...) beam headings ψ in the world [rad]; may be None when ``axis`` is given.
        var_along: Variance along the beam [m²], broadcastable to ``var_across``.
        var_across: Variance across the beam [m²], shape (...); NaN entries give NaN
            covariances.
        axis: Optional (..., 2) unit beam directions (cos ψ, sin ψ), sparing the trigonometry.

    Returns:
        (..., 2, 2) covariances [m²].
    """
    if axis is None:
        c, s = np.cos(heading), np.sin(heading)
    else:
        c, s = axis[..., 0], axis[..., 1]
    var_along = np.broadcast_to(var_along, var_across.shape)
    cov = np.empty((*var_across.shape, 2, 2))
    cov[..., 0, 0] = c * c * var_along + s * s * var_across
    cov[..., 1, 1] = s * s * var_along + c * c * var_across
    cov[..., 0, 1] = c * s * (var_along - var_across)
    cov[..., 1, 0] = cov[..., 0, 1]
    return cov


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


def _sensor_frame(
    sensor_pose: np.ndarray, centre_m: np.ndarray, axis: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(along, across, ux, uy): centre coordinates along and across (left +) the sensor axis.

    ``axis`` (..., 2), the unit axis (cos, sin) of the heading, spares the trigonometry.
    """
    if axis is None:
        ux, uy = np.cos(sensor_pose[..., 2]), np.sin(sensor_pose[..., 2])
    else:
        ux, uy = axis[..., 0], axis[..., 1]
    rx = centre_m[..., 0] - sensor_pose[..., 0]
    ry = centre_m[..., 1] - sensor_pose[..., 1]
    return rx * ux + ry * uy, ry * ux - rx * uy, ux, uy


def _to_world(
    g_along: np.ndarray, g_across: np.ndarray, ux: np.ndarray, uy: np.ndarray
) -> np.ndarray:
    """World vector (..., 2) from components along and across (left +) a sensor axis."""
    # Components are written into one preallocated array (out=), without a stack copy.
    out = np.empty((*np.shape(g_along), 2))
    np.subtract(g_along * ux, g_across * uy, out=out[..., 0])
    np.add(g_along * uy, g_across * ux, out=out[..., 1])
    return out


def cone_geometry(
    sensor_pose: np.ndarray,
    centre_m: np.ndarray,
    obstacle_radius_m: float,
    fov_rad: float,
    min_depth_frac: float = 0.25,
    axis: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`cone_range` and :func:`cone_edge_offset` together.

    ``axis`` (..., 2), the unit sensor axis (cos, sin) of the heading, may be given to spare
    the trigonometry.

    Returns:
        (range, range gradient, edge offset, edge normal) as documented there.
    """
    frame = _sensor_frame(sensor_pose, centre_m, axis)
    rng, grad = _cone_range_in_frame(*frame, obstacle_radius_m, fov_rad, min_depth_frac)
    offset, normal = _edge_offset_in_frame(*frame, fov_rad)
    return rng, grad, offset, normal


def cone_range(
    sensor_pose: np.ndarray,
    centre_m: np.ndarray,
    obstacle_radius_m: float,
    fov_rad: float,
    min_depth_frac: float = 0.25,
    axis: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Range a cone sonar would report for a disc, and its gradient w.r.t. the disc centre.

    The cone model of :func:`mecanav.sensing.sonar.exact_ranges`: the distance from the apex to
    the nearest point of the disc inside the cone, d - R_ob when the centre direction is inside,
    else the first hit of the edge ray on the centre's side, t = b - q with b the projection of
    the centre on that ray and q = sqrt(b² - d² + R_ob²). Near the edges the range grows
    steeply as the centre moves outward, which makes the lateral position observable from
    ranges alone. The edge gradient is ∂t/∂c = e - (b e - c)/q, with q floored at
    ``min_depth_frac`` R_ob (the slope tends to infinity at a grazing hit). An apex inside
    the disc gives 0.

    Args:
        sensor_pose: (..., 3) sensor (x, y, axis heading) in the world.
        centre_m: (..., 2) disc centre [m].
        obstacle_radius_m: Disc radius R_ob [m].
        fov_rad: Full cone angle [rad].
        min_depth_frac: Floor of the edge-hit depth in the gradient, as a fraction of R_ob.
        axis: Optional (..., 2) unit sensor axis (cos, sin) of the heading.

    Returns:
        (range (...) [m], NaN where the disc misses the cone; gradient (..., 2), NaN there too).
    """
    frame = _sensor_frame(sensor_pose, centre_m, axis)
    return _cone_range_in_frame(*frame, obstacle_radius_m, fov_rad, min_depth_frac)


def _cone_range_in_frame(
    along: np.ndarray,
    across: np.ndarray,
    ux: np.ndarray,
    uy: np.ndarray,
    obstacle_radius_m: float,
    fov_rad: float,
    min_depth_frac: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cone_range` from sensor-frame coordinates and the world axis (ux, uy)."""
    side = np.copysign(1.0, across)
    lateral = np.abs(across)
    ch, sh = math.cos(0.5 * fov_rad), math.sin(0.5 * fov_rad)
    d = np.maximum(np.hypot(along, across), 1e-12)
    inside = lateral * ch <= along * sh
    b = along * ch + lateral * sh
    q2 = b * b - d * d + obstacle_radius_m**2
    overlap = d <= obstacle_radius_m  # apex inside the disc: range 0, as the sonar reports
    hit = inside | overlap | ((q2 >= 0.0) & (b > 0.0))
    q = np.sqrt(np.maximum(q2, 0.0))
    inv_q = 1.0 / np.maximum(q, min_depth_frac * obstacle_radius_m)
    g_along = np.where(inside, along / d, ch - (b * ch - along) * inv_q)
    g_across = side * np.where(inside, lateral / d, sh - (b * sh - lateral) * inv_q)
    rng = np.where(overlap, 0.0, np.where(inside, d - obstacle_radius_m, b - q))
    grad = _to_world(g_along, g_across, ux, uy)
    return np.where(hit, rng, np.nan), np.where(hit[..., None], grad, np.nan)


def cone_edge_offset(
    sensor_pose: np.ndarray,
    centre_m: np.ndarray,
    fov_rad: float,
    axis: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Outward distance of a point from the cone edge line on its side, and that edge's normal.

    The edge line on the point's side runs through the apex at axis heading ± fov/2; the signed
    distance of the point to its outer side is o = |across| cos(fov/2) - along sin(fov/2). A
    disc of radius R_ob in front of the apex misses the cone when o > R_ob.

    Args:
        sensor_pose: (..., 3) sensor (x, y, axis heading) in the world.
        centre_m: (..., 2) point, e.g. a disc centre [m].
        fov_rad: Full cone angle [rad].
        axis: Optional (..., 2) unit sensor axis (cos, sin) of the heading.

    Returns:
        (offset (...) [m], outward unit normal (..., 2), the gradient of the offset).
    """
    return _edge_offset_in_frame(*_sensor_frame(sensor_pose, centre_m, axis), fov_rad)


def _edge_offset_in_frame(
    along: np.ndarray, across: np.ndarray, ux: np.ndarray, uy: np.ndarray, fov_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cone_edge_offset` from sensor-frame coordinates and the world axis (ux, uy)."""
    # Components are written into one preallocated array (out=), without a stack copy.
    ch, sh = math.cos(0.5 * fov_rad), math.sin(0.5 * fov_rad)
    offset = np.abs(across) * ch - along * sh
    side_ch = np.copysign(ch, across)
    normal = np.empty((*np.shape(along), 2))
    np.subtract(-sh * ux, side_ch * uy, out=normal[..., 0])
    np.add(-sh * uy, side_ch * ux, out=normal[..., 1])
    return offset, normal


def range_locus_length(
    ranges: np.ndarray, obstacle_radius_m: float, fov_rad: float
) -> tuple[np.ndarray, float]:
    """Lengths of the locus of :func:`range_locus`: (inside arc (...) [m], one edge arc [m])."""
    inside = np.asarray(ranges, dtype=float) + obstacle_radius_m
    return fov_rad * inside, 0.5 * math.pi * obstacle_radius_m


def range_locus(
    ranges: np.ndarray,
    obstacle_radius_m: float,
    fov_rad: float,
    s_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points of the locus of disc centres that a cone sonar sees at a given range.

    A disc of radius R whose centre lies inside the cone echoes at d - R: those centres form
    the arc of radius r + R about the apex between the cone edges. A disc whose centre lies
    outside the cone beyond an edge is first hit on that edge ray, at range r when its centre
    is at distance R from the point p = r e of the edge ray (unit direction e) on the far side:
    c = p + R (cos φ e + sin φ n), n the edge's outward normal, φ from 0 (hit head-on, the end
    of the inside arc) to π/2 (a grazing hit). The locus is these three arcs, parameterized
    by arc length s from the grazing end of the right edge arc (across < 0) to that of the
    left one; its length is ``fov (r + R) + π R`` (:func:`range_locus_length`).

    The range gradient at a locus point is u / cos φ for the edge arcs (u = cos φ e + sin φ n)
    and the radial direction u on the inside arc: a uniform spread of centres near the locus
    puts a density ds cos φ (ds on the inside arc) on its points for a given range.

    Args:
        ranges: (k,) ranges r [m].
        obstacle_radius_m: Disc radius R [m].
        fov_rad: Full cone angle [rad].
        s_m: (k, m) arc-length positions on each row's locus [m], within its length.

    Returns:
        (along, across) (k, m) each: the points in the sensor frame [m]; (u_along, u_across)
        (k, m) each: the unit range-gradient directions u in that frame; cos φ (k, m), 1 on
        the inside arc.
    """
    # The right half is mirrored in place (out=, where=) rather than copied.
    radius, half = obstacle_radius_m, 0.5 * fov_rad
    r = np.asarray(ranges, dtype=float)[:, None]
    rho = r + radius
    half_inside = half * rho
    # Fold onto the left half about the locus' middle; the right half mirrors it.
    t = s_m - (0.5 * math.pi * radius + half_inside)
    right = t < 0.0
    t = np.abs(t)
    on_edge = t > half_inside
    ang = np.where(on_edge, half + (t - half_inside) / radius, t / rho)
    u_along, u_across = np.cos(ang), np.sin(ang)
    ch, sh = math.cos(half), math.sin(half)
    arm = np.where(on_edge, radius, rho)
    foot = on_edge * r
    along = arm * u_along + foot * ch
    across = arm * u_across + foot * sh
    # cos φ = cos(ang - fov/2) on the edge arcs.
    cos_phi = np.where(on_edge, u_along * ch + u_across * sh, 1.0)
    np.negative(across, out=across, where=right)
    np.negative(u_across, out=u_across, where=right)
    return along, across, u_along, u_across, cos_phi


def range_locus_distance(
    along: np.ndarray,
    across: np.ndarray,
    ranges: np.ndarray,
    obstacle_radius_m: float,
    fov_rad: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance of points from the locus of :func:`range_locus` and the locus' normal there.

    The locus is symmetric about the axis and a point is nearest to the half on its own side,
    so the point is folded to across >= 0 and compared with the inside arc (angles 0 to fov/2
    about the apex, radius r + R) and the left edge arc (angles φ from 0 to π/2 about
    p = r e, radius R). The nearest point of an arc is the radial projection where the point's
    angle lies within the arc's span, else the end nearer in angle; no trigonometry is needed.

    Args:
        along: (...) point coordinates along the sensor axis [m].
        across: (...) point coordinates across the axis (left +) [m].
        ranges: (...) ranges r [m].
        obstacle_radius_m: Disc radius R [m].
        fov_rad: Full cone angle [rad].

    Returns:
        (distance (...) [m]; the locus' unit normal (n_along, n_across) (...) each at the
        nearest point, the range-gradient direction there).
    """
    # Temporaries are reused through out= and in-place operators: this runs for every
    # echo-track pair of an association.
    # Temporaries are reused where that is free (it runs on every echo-track pair).
    radius, half = obstacle_radius_m, 0.5 * fov_rad
    ch, sh = math.cos(half), math.sin(half)
    if not np.shape(along) == np.shape(across) == np.shape(ranges):
        along, across, ranges = np.broadcast_arrays(along, across, ranges)
    y = np.abs(across)
    x = along
    # Inside arc: radial direction of the point, or the arc's end (cos a, sin a) beyond it.
    t1, t2 = x * x, y * y
    t1 += t2
    dist_c = np.maximum(np.sqrt(t1, out=t1), 1e-12, out=t1)
    within = np.multiply(y, ch, out=t2) <= x * sh
    in_x = np.where(within, x / dist_c, ch)
    in_y = np.where(within, np.divide(y, dist_c, out=dist_c), sh)
    rho = ranges + radius
    ix, iy = x - rho * in_x, y - rho * in_y
    ix *= ix
    iy *= iy
    ix += iy
    d_in = np.sqrt(ix, out=ix)
    # Left edge arc about p = r e, e = (cos a, sin a), n = (-sin a, cos a): coordinates
    # (a1, a2) of v = c - p along e and n; the span is a1, a2 >= 0.
    vx, vy = x - ranges * ch, y - ranges * sh
    a1 = vx * ch
    a1 += np.multiply(vy, sh, out=iy)
    a2 = np.multiply(vy, ch, out=vy)
    a2 -= np.multiply(vx, sh, out=vx)
    norm_v = np.multiply(a1, a1, out=vx)
    norm_v += np.multiply(a2, a2, out=y)
    np.maximum(np.sqrt(norm_v, out=norm_v), 1e-12, out=norm_v)
    span = (a1 >= 0.0) & (a2 >= 0.0)
    head_on = ~span & (a2 < 0.0) & (a1 > a2)
    b1 = np.where(span, a1 / norm_v, head_on.astype(float))
    b2 = np.where(span, np.divide(a2, norm_v, out=norm_v), (~head_on & ~span).astype(float))
    ex, ey = np.subtract(a1, radius * b1, out=a1), np.subtract(a2, radius * b2, out=a2)
    ex *= ex
    ey *= ey
    ex += ey
    d_edge = np.sqrt(ex, out=ex)
    edge = d_edge < d_in
    n_x = b1 * ch
    n_x -= np.multiply(b2, sh, out=ey)
    n_y = np.multiply(b1, sh, out=b1)
    n_y += np.multiply(b2, ch, out=b2)
    return (
        np.where(edge, d_edge, d_in),
        np.where(edge, n_x, in_x),
        np.copysign(np.where(edge, n_y, in_y), across),
    )


def range_locus_moments(
    ranges: np.ndarray, obstacle_radius_m: float, fov_rad: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean and variances of a disc centre spread over the locus of :func:`range_locus`.

    The density is the one a centre anywhere in the plane puts on the locus for a given range:
    ds on the inside arc (radius ρ = r + R, angle β within ±fov/2), cos φ R dφ on each edge
    arc (c = (r + R cos φ) e + R sin φ n, φ in [0, π/2]). Both are integrated in closed form;
    by symmetry the mean lies on the axis and the covariance is diagonal. The arcs have masses
    fov ρ and R each; with a = fov/2, the inside arc contributes 2 ρ² sin a to the first and
    ρ³ (a ± sin a cos a) to the second moments along / across, an edge arc in its own frame
    (e, n) R (r + π R / 4) and R² / 2 to the first, R (r² + π r R / 2 + 2 R² / 3),
    R² (r / 2 + R / 3) and R³ / 3 to the second moments (ee, en, nn).

    Args:
        ranges: (...) ranges r [m].
        obstacle_radius_m: Disc radius R [m].
        fov_rad: Full cone angle [rad].

    Returns:
        (mean along the axis (...) [m], variance along (...), variance across (...) [m²],
        share of the inside arc in the mass (...)).
    """
    radius, half = obstacle_radius_m, 0.5 * fov_rad
    ca, sa = math.cos(half), math.sin(half)
    r = np.asarray(ranges, dtype=float)
    rho = r + radius
    m_in = fov_rad * rho
    mass = m_in + 2.0 * radius
    # One edge arc in its frame (e, n): first moments fe, fn; second moments see, sen, snn.
    fe = radius * (r + 0.25 * math.pi * radius)
    fn = 0.5 * radius**2
    see = radius * (r * r + 0.5 * math.pi * r * radius + (2.0 / 3.0) * radius**2)
    sen = radius**2 * (0.5 * r + radius / 3.0)
    snn = radius**3 / 3.0
    # Left edge: e = (cos a, sin a), n = (-sin a, cos a); the right one mirrors it.
    first_x = 2.0 * rho**2 * sa + 2.0 * (fe * ca - fn * sa)
    sxx = rho**3 * (half + sa * ca) + 2.0 * (ca * ca * see - 2.0 * ca * sa * sen + sa * sa * snn)
    syy = rho**3 * (half - sa * ca) + 2.0 * (sa * sa * see + 2.0 * ca * sa * sen + ca * ca * snn)
    mean = first_x / mass
    return mean, np.maximum(sxx / mass - mean**2, 0.0), syy / mass, m_in / mass


@dataclass(frozen=True)
class LocusNodes:
    """Quadrature nodes at fixed angles on the locus of :func:`range_locus`.

    ``n_inside`` nodes at the midpoints of equal steps of the angle β over the inside arc and
    ``n_edge`` at those of the angle φ over each edge arc (right edge, inside arc, left edge,
    in order of arc length). A node's position is affine in the range r:
    ``along = ρ a_rho + r a_r + a_0`` (ρ = r + R), the same for ``across``; its range-gradient
    direction u, its cos φ and its arc-length element ``ds = ρ ds_rho + ds_0`` do not depend
    on r. All arrays have shape (m,), m = n_inside + 2 n_edge.
    """

    a_rho: np.ndarray
    a_r: np.ndarray
    a_0: np.ndarray
    c_rho: np.ndarray
    c_r: np.ndarray
    c_0: np.ndarray
    u_along: np.ndarray
    u_across: np.ndarray
    cos_phi: np.ndarray
    ds_rho: np.ndarray
    ds_0: np.ndarray

    @classmethod
    def make(
        cls, n_inside: int, n_edge: int, obstacle_radius_m: float, fov_rad: float
    ) -> LocusNodes:
        """Nodes for a disc radius R [m] and a full cone angle [rad]."""
        radius, half = obstacle_radius_m, 0.5 * fov_rad
        beta = -half + (np.arange(n_inside) + 0.5) * (fov_rad / n_inside)
        phi = (np.arange(n_edge) + 0.5) * (0.5 * math.pi / n_edge)
        ang = half + phi  # left edge: u at angle fov/2 + φ; the right edge mirrors it
        zeros_e, zeros_i = np.zeros(n_edge), np.zeros(n_inside)
        right = slice(None, None, -1)  # the right edge arc, from its grazing end inward

        def join(edge_r: np.ndarray, inside: np.ndarray, edge_l: np.ndarray) -> np.ndarray:
            return np.concatenate([edge_r, inside, edge_l])

        cos_a, sin_a = np.cos(ang), np.sin(ang)
        ea_r = np.full(n_edge, math.cos(half))
        ec_r = np.full(n_edge, math.sin(half))
        out = {
            "a_rho": join(zeros_e, np.cos(beta), zeros_e),
            "a_r": join(ea_r, zeros_i, ea_r),
            "a_0": join(radius * cos_a[right], zeros_i, radius * cos_a),
            "c_rho": join(zeros_e, np.sin(beta), zeros_e),
            "c_r": join(-ec_r, zeros_i, ec_r),
            "c_0": join(-radius * sin_a[right], zeros_i, radius * sin_a),
            "u_along": join(cos_a[right], np.cos(beta), cos_a),
            "u_across": join(-sin_a[right], np.sin(beta), sin_a),
            "cos_phi": join(np.cos(phi)[right], np.ones(n_inside), np.cos(phi)),
            "ds_rho": join(zeros_e, np.full(n_inside, fov_rad / n_inside), zeros_e),
            "ds_0": join(
                np.full(n_edge, radius * 0.5 * math.pi / n_edge),
                zeros_i,
                np.full(n_edge, radius * 0.5 * math.pi / n_edge),
            ),
        }
        return cls(**out)

    def points(self, ranges: np.ndarray, obstacle_radius_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(along, across) (k, m) of the nodes for ranges r (k,) [m] in the sensor frame."""
        r = np.asarray(ranges, dtype=float)[:, None]
        rho = r + obstacle_radius_m
        return (
            rho * self.a_rho + r * self.a_r + self.a_0,
            rho * self.c_rho + r * self.c_r + self.c_0,
        )
