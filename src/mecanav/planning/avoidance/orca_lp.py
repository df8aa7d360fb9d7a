"""ORCA half-planes and the linear programs that pick a velocity from them, over N worlds.

Optimal Reciprocal Collision Avoidance (van den Berg, Guy, Lin and Manocha, 2011) turns each
neighbour into a half-plane of permitted velocities, the ORCA line: a line ``point +
t·direction`` whose left side is permitted. The new velocity is the one closest to the
preferred velocity inside every half-plane and inside the max-speed disc (a 2-D linear program
solved incrementally, one constraint at a time). When the half-planes leave nothing, the
velocity that least violates the worst of them is taken instead (the 3-D linear program,
solved as a sequence of 2-D programs over projected lines).

Everything here is batched: arrays carry a leading axis of W worlds and a line axis of L slots,
with an ``active`` mask for the slots in use. Each constraint is processed for all worlds at
once, and only for the worlds it concerns (gathered with ``np.nonzero``), so the work grows
with what is violated, not with N·L³. Only elementwise arithmetic and exact min/max
reductions are used, so world i's result does not depend on which other worlds are in the
batch. The arithmetic follows the reference implementation's formulas term for term (e.g. a
vector is divided as ``v * (1 / s)``), so results in the same precision agree to rounding.
"""

from __future__ import annotations

import numpy as np

EPSILON = 1e-5
"""Two lines whose directions' determinant is at most this are treated as parallel (the
reference implementation's threshold)."""


def det(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    """2-D cross product a × b = a.x b.y − a.y b.x, elementwise."""
    return ax * by - ay * bx


def _normalize(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vector of (x, y) elementwise, computed as v · (1/|v|); zero vectors stay zero."""
    length = np.sqrt(x * x + y * y)
    inv = 1.0 / np.where(length > 0.0, length, 1.0)
    return x * inv, y * inv


def orca_lines(
    rel_pos: np.ndarray,
    rel_vel: np.ndarray,
    velocity: np.ndarray,
    combined_radius: np.ndarray,
    time_horizon_s: float,
    time_step_s: float,
    responsibility: float,
) -> tuple[np.ndarray, np.ndarray]:
    """ORCA lines of an agent against its neighbours.

    Args:
        rel_pos: (W, L, 2) neighbour centre minus agent centre [m].
        rel_vel: (W, L, 2) agent velocity minus neighbour velocity [m/s].
        velocity: (W, 2) the agent's current velocity [m/s].
        combined_radius: (W, L) sum of both radii [m].
        time_horizon_s: Horizon of the velocity obstacle [s].
        time_step_s: Horizon used when the discs already overlap (one control period) [s].
        responsibility: Share of the avoidance the agent takes on: 0.5 reciprocal (both
            agents run ORCA), 1.0 when the neighbour does not react.

    Returns:
        (direction, point), (W, L, 2) each: the permitted side is left of the direction.
    """
    px, py = rel_pos[..., 0], rel_pos[..., 1]
    vx, vy = rel_vel[..., 0], rel_vel[..., 1]
    dist_sq = px * px + py * py
    r = combined_radius
    r_sq = r * r
    one = np.ones((), dtype=rel_pos.dtype)
    inv_tau = one / np.asarray(time_horizon_s, dtype=rel_pos.dtype)
    inv_dt = one / np.asarray(time_step_s, dtype=rel_pos.dtype)
    apart = dist_sq > r_sq
    # not colliding: vector from the cut-off centre to the relative velocity
    wx, wy = vx - inv_tau * px, vy - inv_tau * py
    w_len_sq = wx * wx + wy * wy
    dot = wx * px + wy * py
    on_cutoff = (dot < 0.0) & (dot * dot > r_sq * w_len_sq)
    # colliding: the cut-off circle of one time step
    cwx, cwy = vx - inv_dt * px, vy - inv_dt * py
    circle = on_cutoff | ~apart
    wx, wy = np.where(apart, wx, cwx), np.where(apart, wy, cwy)
    w_len = np.sqrt(wx * wx + wy * wy)
    inv_w = 1.0 / np.where(w_len > 0.0, w_len, 1.0)
    ux_w, uy_w = wx * inv_w, wy * inv_w
    scale = np.where(apart, r * inv_tau, r * inv_dt) - w_len
    circle_dir = (uy_w, -ux_w)
    circle_u = (scale * ux_w, scale * uy_w)
    # legs (only meaningful where apart and not on the cut-off circle)
    leg = np.sqrt(np.where(apart, dist_sq - r_sq, 0.0))
    inv_d = 1.0 / np.where(dist_sq > 0.0, dist_sq, 1.0)
    left = det(px, py, wx, wy) > 0.0
    lx = np.where(left, px * leg - py * r, -(px * leg + py * r)) * inv_d
    ly = np.where(left, px * r + py * leg, -(-px * r + py * leg)) * inv_d
    proj = vx * lx + vy * ly
    leg_u = (proj * lx - vx, proj * ly - vy)
    dx = np.where(circle, circle_dir[0], lx)
    dy = np.where(circle, circle_dir[1], ly)
    ux = np.where(circle, circle_u[0], leg_u[0])
    uy = np.where(circle, circle_u[1], leg_u[1])
    share = np.asarray(responsibility, dtype=rel_pos.dtype)
    point = np.stack(
        [velocity[:, None, 0] + share * ux, velocity[:, None, 1] + share * uy], axis=-1
    )
    return np.stack([dx, dy], axis=-1), point


def _program1(
    d: np.ndarray,
    p: np.ndarray,
    prev_d: np.ndarray,
    prev_p: np.ndarray,
    prev_active: np.ndarray,
    radius: np.ndarray,
    opt: np.ndarray,
    direction_opt: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The best point on line (d, p) within the disc and the earlier lines' half-planes.

    Args:
        d, p: (W, 2) the line's direction and point.
        prev_d, prev_p: (W, J, 2) the lines before it; prev_active (W, J) those in use.
        radius: (W,) disc radius (max speed) [m/s].
        opt: (W, 2) optimization velocity (a unit direction when ``direction_opt``).
        direction_opt: True: the extreme point farthest along ``opt``; False: the point
            closest to ``opt``.

    Returns:
        (ok, result): (W,) bool, False where nothing on the line is feasible; (W, 2) point.
    """
    dx, dy, px, py = d[:, 0], d[:, 1], p[:, 0], p[:, 1]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    ok = disc >= 0.0
    sq = np.sqrt(np.maximum(disc, 0.0))
    t_left, t_right = -dot - sq, -dot + sq
    if prev_d.shape[1]:
        qx, qy = prev_d[..., 0], prev_d[..., 1]
        den = det(dx[:, None], dy[:, None], qx, qy)
        num = det(qx, qy, px[:, None] - prev_p[..., 0], py[:, None] - prev_p[..., 1])
        parallel = np.abs(den) <= EPSILON
        ok &= ~np.any(prev_active & parallel & (num < 0.0), axis=1)
        t = num / np.where(parallel, 1.0, den)
        bound = prev_active & ~parallel
        right = bound & (den >= 0.0)
        t_right = np.minimum(t_right, np.min(np.where(right, t, np.inf), axis=1))
        t_left = np.maximum(t_left, np.max(np.where(bound & ~right, t, -np.inf), axis=1))
        ok &= t_left <= t_right
    if direction_opt:
        t = np.where(opt[:, 0] * dx + opt[:, 1] * dy > 0.0, t_right, t_left)
    else:
        t = dx * (opt[:, 0] - px) + dy * (opt[:, 1] - py)
        t = np.where(t < t_left, t_left, np.where(t > t_right, t_right, t))
    return ok, np.stack([px + t * dx, py + t * dy], axis=1)


def program2(
    direction: np.ndarray,
    point: np.ndarray,
    active: np.ndarray,
    radius: np.ndarray,
    opt: np.ndarray,
    direction_opt: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The 2-D linear program: the best velocity inside the disc and every active half-plane.

    Args:
        direction, point: (W, L, 2) the lines, in the order they are processed.
        active: (W, L) lines in use.
        radius: (W,) max speed [m/s].
        opt: (W, 2) preferred velocity (a unit direction when ``direction_opt``) [m/s].
        direction_opt: Optimize a direction instead of the distance to ``opt``.

    Returns:
        (result, fail): (W, 2) velocity; (W,) index of the line at which the program became
        infeasible, L where it is feasible (the result then satisfies the lines before it).
    """
    n_worlds, n_lines = active.shape
    ox, oy = opt[:, 0], opt[:, 1]
    if direction_opt:
        result = np.stack([ox * radius, oy * radius], axis=1)
    else:
        outside = ox * ox + oy * oy > radius * radius
        nx, ny = _normalize(ox, oy)
        result = np.where(
            outside[:, None], np.stack([nx * radius, ny * radius], axis=1), opt
        ).astype(opt.dtype)
    fail = np.full(n_worlds, n_lines)
    for i in range(n_lines):
        d, p = direction[:, i], point[:, i]
        viol = (
            active[:, i]
            & (fail == n_lines)
            & (det(d[:, 0], d[:, 1], p[:, 0] - result[:, 0], p[:, 1] - result[:, 1]) > 0.0)
        )
        idx = np.nonzero(viol)[0]
        if not len(idx):
            continue
        ok, new = _program1(
            d[idx],
            p[idx],
            direction[idx, :i],
            point[idx, :i],
            active[idx, :i],
            radius[idx],
            opt[idx],
            direction_opt,
        )
        result[idx[ok]] = new[ok]
        fail[idx[~ok]] = i
    return result, fail


def program3(
    direction: np.ndarray,
    point: np.ndarray,
    active: np.ndarray,
    begin: np.ndarray,
    radius: np.ndarray,
    result: np.ndarray,
) -> np.ndarray:
    """The 3-D fallback: the velocity minimizing the largest violation of the half-planes.

    Starting at each world's failing line ``begin``, every line still violated by more than
    the current worst violation is enforced exactly while the earlier lines are relaxed
    together (projected onto it), which solves a 2-D program in the line's normal direction.

    Args:
        direction, point: (W, L, 2) the lines; active (W, L) those in use.
        begin: (W,) the line at which :func:`program2` failed.
        radius: (W,) max speed [m/s].
        result: (W, 2) the velocity :func:`program2` had reached.

    Returns:
        (W, 2) velocity.
    """
    result = result.copy()
    distance = np.zeros(len(begin), dtype=result.dtype)
    for i in range(direction.shape[1]):
        d, p = direction[:, i], point[:, i]
        worse = det(d[:, 0], d[:, 1], p[:, 0] - result[:, 0], p[:, 1] - result[:, 1])
        idx = np.nonzero(active[:, i] & (begin <= i) & (worse > distance))[0]
        if not len(idx):
            continue
        di, pi = d[idx], p[idx]
        proj_d, proj_p, proj_active = _projected_lines(
            di, pi, direction[idx, :i], point[idx, :i], active[idx, :i]
        )
        opt = np.stack([-di[:, 1], di[:, 0]], axis=1)
        new, fail = program2(proj_d, proj_p, proj_active, radius[idx], opt, direction_opt=True)
        # a failure here is rounding only (the previous result is feasible): keep it
        new = np.where((fail < i)[:, None], result[idx], new)
        result[idx] = new
        distance[idx] = det(di[:, 0], di[:, 1], pi[:, 0] - new[:, 0], pi[:, 1] - new[:, 1])
    return result


def _projected_lines(
    d: np.ndarray, p: np.ndarray, prev_d: np.ndarray, prev_p: np.ndarray, prev_active: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lines of equal violation between line (d, p) (W, 2) and each earlier line (W, J, 2)."""
    dx, dy = d[:, 0:1], d[:, 1:2]
    qx, qy = prev_d[..., 0], prev_d[..., 1]
    determinant = det(dx, dy, qx, qy)
    parallel = np.abs(determinant) <= EPSILON
    same = parallel & (dx * qx + dy * qy > 0.0)
    px, py = p[:, 0:1], p[:, 1:2]
    s = det(qx, qy, px - prev_p[..., 0], py - prev_p[..., 1]) / np.where(parallel, 1.0, determinant)
    point = np.stack(
        [
            np.where(parallel, 0.5 * (px + prev_p[..., 0]), px + s * dx),
            np.where(parallel, 0.5 * (py + prev_p[..., 1]), py + s * dy),
        ],
        axis=-1,
    )
    ndx, ndy = _normalize(qx - dx, qy - dy)
    return np.stack([ndx, ndy], axis=-1), point, prev_active & ~same


def solve(
    direction: np.ndarray,
    point: np.ndarray,
    active: np.ndarray,
    max_speed: np.ndarray,
    preferred: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The ORCA velocity: the 2-D program, and the 3-D one where the 2-D is infeasible.

    Args:
        direction, point: (W, L, 2) ORCA lines; active (W, L) those in use.
        max_speed: (W,) max speed [m/s].
        preferred: (W, 2) preferred velocity [m/s].

    Returns:
        (velocity, feasible): (W, 2) [m/s]; (W,) bool, False where the 3-D fallback was used.
    """
    result, fail = program2(direction, point, active, max_speed, preferred)
    infeasible = fail < active.shape[1]
    idx = np.nonzero(infeasible)[0]
    if len(idx):
        result[idx] = program3(
            direction[idx], point[idx], active[idx], fail[idx], max_speed[idx], result[idx]
        )
    return result, ~infeasible
