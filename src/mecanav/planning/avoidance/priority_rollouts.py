"""Compiled rollouts of the priority avoidance: each option's motion over the horizon and its
closest approach to every object, for the tick of ``priority_kernels.py``.

Also the scalar helpers both modules use. The options reach these functions as plain numbers
(the parameter arrays' indices are ``priority_kernels.py``'s own constants, and numba renews a
kernel's disk cache only when its own source file changes). The path reference is sampled once per distinct sample time
of a world: options of one progress rate share their samples, and a sample time equal to the
world's progress or to a clipped end of the reference (0 or the duration) reuses the sample
already taken there (the same function of the same number, so the same bits). Like the
tick's per-world functions, these are compiled without reference counting (``_nrt=False``,
see ``priority_kernels.py``), so they allocate nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mecanav.planning.reference_kernel import path_direction_at, sample_at


@njit(cache=True, _nrt=False)
def _npmin(a: float, b: float) -> float:
    """np.minimum of two floats (NaN propagates)."""
    if a != a or b != b:
        return np.nan
    return a if a <= b else b


@njit(cache=True, _nrt=False)
def _clip(x: float, lo: float, hi: float) -> float:
    """np.clip of a float."""
    return min(max(x, lo), hi)


@njit(cache=True, _nrt=False)
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)


@njit(cache=True, _nrt=False)
def _known(memo, n_memo, tau):
    """Row of memo[:n_memo] taken at exactly the time tau (the same float, sign of zero
    included), or -1."""
    for i in range(n_memo):
        t = memo[i, 0]
        if t == tau and math.copysign(1.0, t) == math.copysign(1.0, tau):
            return i
    return -1


@njit(cache=True, _nrt=False, inline="always")
def _path_samples(ref, ts, progress, rate, end, tangent, out, memo, n_memo):
    """The path reference over the horizon at a progress rate: x, y and the frame's direction
    (ux, uy) at each sample time (clipped to [0, end], the reference's duration), into out
    (M, 4). A time already in memo[:n_memo] (rows of
    time, x, y, ux, uy) is copied from there; a sample at a clipped end (0 or the duration)
    is added to it. With the tangent heading, a sample whose heading equals the previous
    one's (the same float, sign of zero included) takes its direction again, as for a path of
    one heading. Returns the new count of memo rows."""
    last_th, last_ux, last_uy = np.nan, 0.0, 0.0
    for m in range(len(ts)):
        tau = _clip(progress + rate * ts[m], 0.0, end)
        i = _known(memo, n_memo, tau)
        if i >= 0:
            out[m, 0], out[m, 1], out[m, 2], out[m, 3] = (
                memo[i, 1],
                memo[i, 2],
                memo[i, 3],
                memo[i, 4],
            )
            continue
        x, y, th, vx, vy, _ = sample_at(ref, tau)
        if tangent:
            if th == last_th and math.copysign(1.0, th) == math.copysign(1.0, last_th):
                ux, uy = last_ux, last_uy
            else:
                ux, uy = math.cos(th), math.sin(th)
                last_th, last_ux, last_uy = th, ux, uy
        else:
            ux, uy = path_direction_at(vx, vy, th)
        out[m, 0], out[m, 1], out[m, 2], out[m, 3] = x, y, ux, uy
        if (tau == 0.0 or tau == end) and n_memo < memo.shape[0]:
            memo[n_memo, 0], memo[n_memo, 1], memo[n_memo, 2] = tau, x, y
            memo[n_memo, 3], memo[n_memo, 4] = ux, uy
            n_memo += 1
    return n_memo


@njit(cache=True, _nrt=False, inline="always")
def _rollout(path, ts, px, py, offset, lat, is_return, return_speed, out):
    """One option's positions over the horizon into out (M, 2): the path samples (M, 4) moved
    sideways by the option's offset, shifted to start at the robot (px, py)."""
    x0, y0 = 0.0, 0.0
    for m in range(len(ts)):
        back = _sign(offset) * max(abs(offset) - return_speed * ts[m], 0.0)
        d = back if is_return else offset + lat * ts[m]
        x, y = path[m, 0] + d * -path[m, 3], path[m, 1] + d * path[m, 2]
        if m == 0:
            x0, y0 = x, y
        out[m, 0], out[m, 1] = x - x0 + px, y - y0 + py


@njit(cache=True, _nrt=False)
def _closest_exact(robot, ox, oy, ovx, ovy, ts):
    """Closest distance and its time between a rollout (M, 2) and a moving point, every
    segment's distance taken (the reference loop, also the one that meets a NaN first)."""
    k, best, best_frac = 0, np.inf, 0.0
    for m in range(len(ts) - 1):
        qx, qy, frac = _segment_gap(robot, ox, oy, ovx, ovy, ts, m)
        dist = math.hypot(qx, qy)
        if dist != dist:
            return dist, (m + frac) * (ts[1] - ts[0])
        if m == 0 or dist < best:
            k, best, best_frac = m, dist, frac
    return best, (k + best_frac) * (ts[1] - ts[0])


@njit(cache=True, _nrt=False)
def _segment_gap(robot, ox, oy, ovx, ovy, ts, m):
    """Offset (x, y) from a moving point to a rollout (M, 2) where segment m passes it
    closest, and that point's fraction along the segment."""
    d0x = robot[m, 0] - (ox + ovx * ts[m])
    d0y = robot[m, 1] - (oy + ovy * ts[m])
    ddx = robot[m + 1, 0] - (ox + ovx * ts[m + 1]) - d0x
    ddy = robot[m + 1, 1] - (oy + ovy * ts[m + 1]) - d0y
    dd2 = ddx * ddx + ddy * ddy
    frac = _clip(-(d0x * ddx + d0y * ddy) / max(dd2, 1e-12), 0.0, 1.0)
    return d0x + ddx * frac, d0y + ddy * frac, frac


@njit(cache=True, _nrt=False)
def _fraction(num: float, den: float) -> float:
    """np.clip(num / den, 0, 1) for den > 0, without the division where the quotient is
    clipped: for a finite den, num >= den gives a quotient of at least 1 (the division rounds
    monotonically), and num below -den * 1e-300 one below -1e-300 (no zero of either sign),
    so the clip gives 1.0 and 0.0 exactly as it does for the quotient. NaN, an infinite den
    (inf / inf is NaN) and the rest divide."""
    if den <= 1.7976931348623157e308:
        if num >= den:
            return 1.0
        if num < 0.0 and -num >= den * 1e-300:
            return 0.0
    return _clip(num / den, 0.0, 1.0)


@njit(cache=True, _nrt=False, inline="always")
def _closest_along(robot, ox, oy, ovx, ovy, ts, sq):
    """Closest distance and its time between a rollout (M, 2) and a moving point: the numbers
    of :func:`_closest_exact`, with the distance (a hypot) taken only on the segments whose
    squared distance is within 1e-12 relative of the least. The others are farther than that
    margin, far beyond the rounding of either number, so they could be neither the first
    minimum nor tie with it. A NaN goes to the reference loop. Each segment's offset and
    fraction (the arithmetic of :func:`_segment_gap`, a segment's end offset being the next
    one's start) are kept in sq (>= M - 1, 4) for the second pass."""
    n, low = len(ts) - 1, np.inf
    d1x = robot[0, 0] - (ox + ovx * ts[0])
    d1y = robot[0, 1] - (oy + ovy * ts[0])
    for m in range(n):
        d0x, d0y = d1x, d1y
        d1x = robot[m + 1, 0] - (ox + ovx * ts[m + 1])
        d1y = robot[m + 1, 1] - (oy + ovy * ts[m + 1])
        ddx, ddy = d1x - d0x, d1y - d0y
        dd2 = ddx * ddx + ddy * ddy
        frac = _fraction(-(d0x * ddx + d0y * ddy), max(dd2, 1e-12))
        qx, qy = d0x + ddx * frac, d0y + ddy * frac
        s = qx * qx + qy * qy
        if s != s:
            return _closest_exact(robot, ox, oy, ovx, ovy, ts)
        sq[m, 0], sq[m, 1], sq[m, 2], sq[m, 3] = s, qx, qy, frac
        low = min(low, s)
    bound = low * (1.0 + 1e-12) + 1e-300
    k, best, best_frac, first = 0, np.inf, 0.0, True
    for m in range(n):
        if sq[m, 0] <= bound:
            dist = math.hypot(sq[m, 1], sq[m, 2])
            if first or dist < best:
                k, best, best_frac, first = m, dist, sq[m, 3], False
    return best, (k + best_frac) * (ts[1] - ts[0])


@njit(cache=True, _nrt=False)
def _closest_straight(px, py, vx, vy, ox, oy, ovx, ovy, horizon):
    """Closest distance and its time, robot and point at constant velocity."""
    dpx, dpy = px - ox, py - oy
    dvx, dvy = vx - ovx, vy - ovy
    dv2 = dvx * dvx + dvy * dvy
    t = _clip(-(dpx * dvx + dpy * dvy) / max(dv2, 1e-12), 0.0, horizon)
    return math.hypot(dpx + dvx * t, dpy + dvy * t), t


@njit(cache=True, _nrt=False)
def _same_option(v, robot, rates, opt, path, done):
    """The first option already done (done (V,)) whose motion equals option v's exactly (the
    same rollout (M, 2) along the path, or the same velocity), or -1. Its closest approaches
    are then the same numbers, so they are copied instead of computed again."""
    for u in range(len(done)):
        if not done[u] or u == v:
            continue
        if path:
            if rates[u] != rates[v]:
                continue
            same = True
            for m in range(robot.shape[1]):
                if robot[u, m, 0] != robot[v, m, 0] or robot[u, m, 1] != robot[v, m, 1]:
                    same = False
                    break
        else:
            same = opt[u, 0] == opt[v, 0] and opt[u, 1] == opt[v, 1]
        if same:
            return u
    return -1


@njit(cache=True, _nrt=False, inline="always")
def _predict(
    w, s_f, ref, ts, pose, opt, obj, live, cand_rate, cand_lat, speed, return_speed, end,
    horizon, tangent, path, closest, when, robot, paths, rates, memo, sq, need, done,
):  # fmt: skip
    """Closest approach and its time (V, O) to every valid object (their indices live; without
    one, +inf and 0 in the option's whole row; an invalid object's entries are not written, and
    no one reads them) of each option v with need[v] that is not done[v] yet; marks them done.
    The rollouts
    (robot (V, M, 2), from the path samples paths (V, M, 4) of each option's rate, rates (V,))
    are made only if there is an object. An option's numbers depend on its own motion only, so
    any subset, in any order, gets the numbers the loop over every option gives it. memo[0]
    holds the path sample at the world's progress (time, x, y, ux, uy), the other rows keep
    samples at the reference's ends; sq (>= M - 1, 4) is the closest approaches' scratch. The
    options: the cruise speed [m/s], the way back's lateral speed [m/s], the reference's
    duration and the horizon [s], the tangent heading and the path prediction (bool)."""
    c = len(cand_rate)
    any_obj = len(live) > 0
    px, py = pose[w, 0], pose[w, 1]
    n_memo = 1
    for v in range(c + 2):
        if not need[v] or done[v]:
            continue
        if not any_obj:
            closest[v, :] = np.inf
            when[v, :] = 0.0
            done[v] = True
            continue
        if path:
            if v < c:
                rate, lat = cand_rate[v], cand_lat[v] * speed
            elif v == c:
                rate, lat = 1.0, 0.0
            else:
                rate, lat = s_f[1], s_f[3]
            rates[v] = rate
            same = -1  # options of one progress rate share their path samples
            for u in range(c + 2):
                if done[u] and rates[u] == rate:
                    same = u
                    break
            if same < 0:
                n_memo = _path_samples(ref, ts, s_f[0], rate, end, tangent, paths[v], memo, n_memo)
            else:  # (element by element: a slice assignment may allocate a copy)
                for m in range(paths.shape[1]):
                    for q in range(paths.shape[2]):
                        paths[v, m, q] = paths[same, m, q]
            _rollout(paths[v], ts, px, py, s_f[2], lat, v == c, return_speed, robot[v])
        twin = _same_option(v, robot, rates, opt, path, done)
        done[v] = True
        if twin >= 0:  # an option done moves exactly alike: its results, bit for bit
            for o in live:
                closest[v, o], when[v, o] = closest[twin, o], when[twin, o]
            continue
        for o in live:
            if path:
                closest[v, o], when[v, o] = _closest_along(
                    robot[v], obj[o, 0], obj[o, 1], obj[o, 2], obj[o, 3], ts, sq
                )
            else:
                closest[v, o], when[v, o] = _closest_straight(
                    px, py, opt[v, 0], opt[v, 1], obj[o, 0], obj[o, 1], obj[o, 2], obj[o, 3],
                    horizon,
                )  # fmt: skip
