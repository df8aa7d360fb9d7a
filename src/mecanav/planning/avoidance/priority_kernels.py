"""Compiled tick of the priority avoidance: :meth:`PriorityPlanner.plan` world by world.

The numpy planner (priority.py with geometry.py) is the reference; this is the same tick as
compiled loops, for one world and small batches where numpy's per-call overhead dominates, and
for large batches where most worlds have nothing near. Every formula is the reference's, in the
same order; results differ from it only by rounding (the reference sampler's matrix products
and numpy's own power and arctangent routines), about 1e-16 relative.

The scalar options travel in one float array (``P_*`` indices) and the flags in one int array
(``F_*``), so that a call has few arguments; ``priority_rollouts.py`` holds each option's
rollout and closest approaches. The loop over worlds is compiled code; each world
only evaluates the objects it has (no rollout at all for a world with nothing near).

The functions a world runs are compiled without numba's reference counting (``_nrt=False``):
they allocate nothing, and with it every call between them counted each array argument (the
scratch tuple's too) up and down again, atomic operations that took about 40 % of the
kernel's time at N = 1024. Only the functions that allocate (the scratch, the results, the
loops over worlds) keep it; a world's rows are written through its index, not row views.
The functions with long argument lists called once or several times a world (``_option_ok``,
``_candidate``, ``_evaluate``, the rollouts' ``_predict`` and what it calls, ``_plan_world``
itself into the loop over a span's worlds, ``_plan_rows``) are inlined where they are called
(numba's ``inline="always"``): numba passes an array as 5 + 2 ndim machine words, and these
calls pushed hundreds of words each. A world's loops over objects visit only its valid ones
(their indices, ``_live``); an invalid object's closest approaches are never written or read.
The allocations (the scratch, the results) are in ``priority_scratch.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mecanav.planning.avoidance.priority_rollouts import _clip, _npmin, _predict, _sign
from mecanav.planning.avoidance.priority_scratch import _outputs, _results, _work
from mecanav.planning.reference_kernel import path_direction_at, sample_at, wrap
from mecanav.types import AVOIDING, RETURNING, STOPPED, TRACKING

(
    P_SPEED, P_SAFE, P_ECHO_SAFE, P_RETURN_SPEED, P_HORIZON, P_TRIGGER, P_TRIGGER_SAFE,
    P_MIN_AGE, P_STATIC_SPEED, P_ECHO_MARGIN, P_ECHO_CONE, P_ECHO_RANGE, P_SWITCH, P_MIN_HOLD,
    P_MAX_OFFSET, P_DV, P_DV_RATE, P_DT, P_RADIUS, P_OBSTACLE_RADIUS, P_ESCAPE_GAP, P_ESCAPE_AGE,
    P_DURATION, P_MOUNT_RADIUS, P_SIDE_HOLD, P_CROSS_SPEED, N_PARAMS,
) = range(27)  # fmt: skip
"""Indices of the float parameters (see ``PriorityPlanner._kernel_params``)."""

(
    F_STOP, F_STRAIGHT, F_MIN_READINGS, F_PREDICTED, F_PATH, F_BEST, F_ECHO_POINTS, F_ESCAPE,
    F_TANGENT, F_SONAR, F_DEFER, N_FLAGS,
) = range(12)  # fmt: skip
"""Indices of the int parameters (``F_DEFER``: whether :func:`_choose` leaves the closest
approaches of a candidate an echo blocks until its score is read; the results are the same
bits either way, and the planner sets it)."""


@njit(cache=True, _nrt=False)
def _argmin(x: np.ndarray, n: int) -> int:
    """np.argmin of x[:n]: the first minimum, or the first NaN."""
    k, best = 0, x[0]
    for i in range(n):
        if x[i] != x[i]:
            return i
        if x[i] < best:
            k, best = i, x[i]
    return k


@njit(cache=True, _nrt=False)
def _velocity_std(cov: np.ndarray) -> float:
    """RMS velocity standard deviation of a (4, 4) covariance, 0 without one."""
    var = cov[2, 2] + cov[3, 3]
    half = (var if var > 0.0 or var != var else 0.0) / 2.0
    if half != half:
        return 0.0
    return math.sqrt(min(half, 1.7976931348623157e308))


@njit(cache=True, _nrt=False)
def _threats(w, track_id, n_readings, position, velocity, cov, extra, prm, flg, ux, uy, obj,
             dirn):  # fmt: skip
    """Usable tracks of world w into obj[:T] (x, y, vx, vy, valid, extra radius) and their
    crossing direction relative to the path direction (ux, uy)."""
    for t in range(track_id.shape[1]):
        valid = track_id[w, t] >= 0 and n_readings[w, t] >= flg[F_MIN_READINGS]
        x = position[w, t, 0] if valid else 0.0
        y = position[w, t, 1] if valid else 0.0
        vx, vy = velocity[w, t, 0], velocity[w, t, 1]
        speed = math.hypot(vx, vy) if valid else 0.0
        # (the covariance read only for a valid track: no other reads its limit)
        moving = valid and speed >= max(prm[P_STATIC_SPEED], 2.0 * _velocity_std(cov[w, t]))
        vx, vy = (vx, vy) if moving else (0.0, 0.0)
        obj[t, 0], obj[t, 1], obj[t, 2], obj[t, 3] = x, y, vx, vy
        obj[t, 4] = 1.0 if valid else 0.0
        obj[t, 5] = extra[w, t] if valid else 0.0
        cross = ux * vy - uy * vx
        oncoming = ux * vx + uy * vy < 0.0 and abs(cross) < prm[P_CROSS_SPEED]
        dirn[t] = _sign(cross) if moving and not oncoming else 0.0


@njit(cache=True, _nrt=False)
def _echoes(w, pose, ranges, mount, pointing, prm, obj, first):
    """Each sonar's latest echo of world w as a standing point into obj[first:]; a sonar
    without an echo in range gives an invalid point at 0 (no one reads its place)."""
    theta = pose[w, 2]
    for s in range(len(mount)):
        r, o = ranges[w, s], first + s
        obj[o, 0], obj[o, 1], obj[o, 2], obj[o, 3], obj[o, 4], obj[o, 5] = (0.0,) * 6
        if not (r == r and r < prm[P_ECHO_RANGE]):
            continue
        m = theta + mount[s]
        x = pose[w, 0] + prm[P_MOUNT_RADIUS] * math.cos(m)
        y = pose[w, 1] + prm[P_MOUNT_RADIUS] * math.sin(m)
        heading = wrap(theta + pointing[s])
        obj[o, 0] = x + r * math.cos(heading)
        obj[o, 1] = y + r * math.sin(heading)
        obj[o, 4] = 1.0


@njit(cache=True, _nrt=False)
def _options(bvx, bvy, nx, ny, rate, lat, ret_lat, cand_rate, cand_lat, speed, opt):
    """World velocity of each candidate, the way back and the current course into opt."""
    c = len(cand_rate)
    for j in range(c):
        s = cand_lat[j] * speed
        opt[j, 0] = cand_rate[j] * bvx + s * nx
        opt[j, 1] = cand_rate[j] * bvy + s * ny
    opt[c, 0], opt[c, 1] = bvx + ret_lat * nx, bvy + ret_lat * ny
    opt[c + 1, 0] = rate * bvx + lat * nx
    opt[c + 1, 1] = rate * bvy + lat * ny


@njit(cache=True, _nrt=False)
def _clear(closest_v, obj, live, now, margin, prm, n_tracks):
    """No valid object (their indices live) comes closer than its safety distance plus margin
    (or, already inside it, than it is now less 1 cm) over the horizon."""
    for o in live:
        safe = prm[P_SAFE] + obj[o, 5] if o < n_tracks else prm[P_ECHO_SAFE]
        if not closest_v[o] >= _npmin(safe + margin, now[o] - 0.01):
            return False
    return True


@njit(cache=True, _nrt=False)
def _echo_free(w, vx, vy, pose, ranges, pointing, prm):
    """No sonar echo closer than the echo margin around a motion direction (standing still is
    never blocked)."""
    if math.hypot(vx, vy) <= 1e-9:
        return True
    heading = math.atan2(vy, vx) - pose[w, 2]
    for s in range(len(pointing)):
        r = ranges[w, s]
        near = r == r and r < prm[P_ECHO_MARGIN]
        if near and abs(wrap(pointing[s] - heading)) <= prm[P_ECHO_CONE]:
            return False
    return True


@njit(cache=True, _nrt=False)
def _echo_near(w, ranges, prm):
    """Whether any sonar of world w has an echo closer than the echo margin (without one, no
    motion direction is blocked by an echo)."""
    for s in range(ranges.shape[1]):
        r = ranges[w, s]
        if r == r and r < prm[P_ECHO_MARGIN]:
            return True
    return False


@njit(cache=True, _nrt=False)
def _now(w, pose, obj, live, now):
    """Distance now from world w's robot to each valid object (their indices live; only those
    are read)."""
    for o in live:
        now[o] = math.hypot(pose[w, 0] - obj[o, 0], pose[w, 1] - obj[o, 1])


@njit(cache=True, _nrt=False, inline="always")
def _option_ok(w, v, s_f, s_i, pose, ranges, pointing, opt, obj, live, n_tracks, closest,
               cand_lat, prm, flg, feasible, score, now, check_echoes):  # fmt: skip
    """Whether option v keeps clear: for a candidate v < C also its feasibility and score into
    feasible[v], score[v]; v == C is the way back. The current choice and the way back are
    kept without margin, a switch to another candidate needs the switch margin."""
    c = len(cand_lat)
    echo_ok = not check_echoes or _echo_free(w, opt[v, 0], opt[v, 1], pose, ranges, pointing, prm)
    margin = 0.0 if v == c or v == s_i[1] else prm[P_SWITCH]
    keep = echo_ok and _clear(closest[v], obj, live, now, margin, prm, n_tracks)
    if v == c:
        return keep
    offset = s_f[2]
    corridor = not (cand_lat[v] * _sign(offset) > 0.0 and abs(offset) >= prm[P_MAX_OFFSET])
    feasible[v] = keep and corridor
    if flg[F_BEST] != 0:
        gap = np.inf
        for o in live:
            safe = prm[P_SAFE] + obj[o, 5] if o < n_tracks else prm[P_ECHO_SAFE]
            gap = _npmin(gap, closest[v, o] - safe)
        score[v] = gap if corridor else -np.inf
    return keep


@njit(cache=True, _nrt=False)
def _triggered(w, pose, ux, uy, obj, n_tracks, closest, when, age, prm, flg, work):
    """Whether world w triggers, and its most threatening track."""
    if n_tracks == 0:
        return False, 0
    course, straight = closest[closest.shape[0] - 1], flg[F_STRAIGHT]
    blocking_t, measured_s = work[0], work[1]
    triggered, blocking = False, False
    for t in range(n_tracks):
        valid = obj[t, 4] != 0.0
        rx, ry = obj[t, 0] - pose[w, 0], obj[t, 1] - pose[w, 1]
        ahead = rx * ux + ry * uy > -0.1
        rim = (
            math.hypot(rx, ry) - prm[P_RADIUS] - prm[P_OBSTACLE_RADIUS] - obj[t, 5]
            if valid and ahead
            else np.inf
        )
        measured, score = rim < prm[P_TRIGGER], rim
        if flg[F_PREDICTED] != 0:
            close = valid and ahead and age[w, t] >= prm[P_MIN_AGE]
            close = close and course[t] < prm[P_TRIGGER_SAFE] + obj[t, 5]
            measured = measured or close
            score = course[t] - (prm[P_SAFE] + obj[t, 5]) if close else rim
        block = valid and ahead and closest[straight, t] < prm[P_SAFE] + obj[t, 5]
        blocking_t[t] = when[straight, t] if block else np.inf
        measured_s[t] = score if measured else np.inf
        triggered, blocking = triggered or measured, blocking or block
    if blocking:
        return triggered, _argmin(blocking_t, n_tracks)
    return triggered, _argmin(measured_s, n_tracks)


@njit(cache=True, _nrt=False)
def _path_side(points, x, y):
    """+1 where (x, y) lies left of the path polyline at its nearest segment, else -1, and
    its distance from that segment [m]."""
    best, cross = np.inf, 0.0
    for j in range(points.shape[0] - 1):
        ax, ay = points[j, 0], points[j, 1]
        dx, dy = points[j + 1, 0] - ax, points[j + 1, 1] - ay
        rx, ry = x - ax, y - ay
        t = _clip((rx * dx + ry * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        dist = math.hypot(rx - t * dx, ry - t * dy)
        if dist != dist:
            return (1.0 if dx * ry - dy * rx > 0.0 else -1.0), dist
        if j == 0 or dist < best:
            best, cross = dist, dx * ry - dy * rx
    return (1.0 if cross > 0.0 else -1.0), best


@njit(cache=True, _nrt=False)
def _order_for(w, threat, pose, obj, dirn, age, points, nx, ny, prm, flg, n_tracks, held):
    """Index into ORDER_KEYS for the threatening track's crossing direction (or its side);
    ``held`` (-1: none) is the order of a world avoiding and out on its side by
    ``side_hold_m``, whose side a track within ``side_hold_m`` of the path keeps."""
    if n_tracks == 0:
        return 2
    side, dist = _path_side(points, obj[threat, 0], obj[threat, 1])
    if held >= 2 and dist < prm[P_SIDE_HOLD]:
        side = 1.0 if held % 2 == 0 else -1.0
    young = age[w, threat] < prm[P_MIN_AGE]
    d = 0.0 if young else dirn[threat]
    still = (4 if side > 0 else 5) if young else (2 if side > 0 else 3)
    order = 0 if d > 0 else (1 if d < 0 else still)
    if flg[F_ESCAPE] == 0:
        return order
    rx, ry = obj[threat, 0] - pose[w, 0], obj[threat, 1] - pose[w, 1]
    gap = math.hypot(rx, ry) - prm[P_RADIUS] - prm[P_OBSTACLE_RADIUS] - obj[threat, 5]
    ahead = rx * ny + ry * -nx > 0.0
    close = age[w, threat] < prm[P_ESCAPE_AGE] and ahead and gap < prm[P_ESCAPE_GAP]
    if close:
        return 6 if side > 0 else 7
    return order


@njit(cache=True, _nrt=False, inline="always")
def _candidate(v, w, s_f, s_i, ref, ts, pose, ranges, pointing, cand_rate, cand_lat, prm, flg,
               work, live, n_tracks, echoes, defer):  # fmt: skip
    """Candidate v's closest approaches (unless done already), feasibility and score. With
    ``defer``, a candidate not done yet that an echo blocks or that leaves the corridor is
    infeasible without its closest approaches (:func:`_option_ok` reads none for it); its
    score, -inf outside the corridor, is otherwise left to a later call without ``defer``
    (the same numbers whenever it is evaluated). Returns whether that call is due."""
    obj, _, opt, closest, when, robot, paths, rates, feasible, score, now, _ = work[:12]
    memo, sq, need, done = work[12:16]
    check = echoes
    if not done[v]:
        if defer:
            offset = s_f[2]
            corridor = not (cand_lat[v] * _sign(offset) > 0.0 and abs(offset) >= prm[P_MAX_OFFSET])
            if not corridor or (
                echoes and not _echo_free(w, opt[v, 0], opt[v, 1], pose, ranges, pointing, prm)
            ):
                feasible[v] = False
                if not corridor:
                    score[v] = -np.inf
                return corridor
            check = False  # (no echo blocks it: the check is not made again)
        need[v] = True
        _predict(w, s_f, ref, ts, pose, opt, obj, live, cand_rate, cand_lat, prm[P_SPEED],
                 prm[P_RETURN_SPEED], prm[P_DURATION], prm[P_HORIZON], flg[F_TANGENT] != 0,
                 flg[F_PATH] != 0, closest, when, robot, paths, rates, memo, sq, need,
                 done)  # fmt: skip
    _option_ok(w, v, s_f, s_i, pose, ranges, pointing, opt, obj, live, n_tracks, closest,
               cand_lat, prm, flg, feasible, score, now, check)  # fmt: skip
    return False


@njit(cache=True, _nrt=False)
def _choose(order, orders, w, s_f, s_i, ref, ts, pose, ranges, pointing, cand_rate, cand_lat,
            prm, flg, work, live, n_tracks, echoes):  # fmt: skip
    """First feasible candidate of the priority order; if none, stop, or with the "best"
    fallback the candidate of largest score (first in the order on a tie). Candidates are
    evaluated as the order reaches them: those after the first feasible one are not read. A
    candidate an echo blocks has its closest approaches (its score) taken only if the
    fallback reads them."""
    feasible, score = work[8], work[9]
    ranked = orders[order]
    pending, defer = 0, flg[F_DEFER] != 0  # bit j of pending: ranked[j]'s score is still due
    for j in range(len(ranked)):
        if _candidate(ranked[j], w, s_f, s_i, ref, ts, pose, ranges, pointing, cand_rate,
                      cand_lat, prm, flg, work, live, n_tracks, echoes, defer and j < 63):  # fmt: skip
            pending |= 1 << j
        if feasible[ranked[j]]:
            return ranked[j]
    if flg[F_BEST] == 0:
        return flg[F_STOP]
    for j in range(len(ranked)):
        if pending & (1 << j):
            _candidate(ranked[j], w, s_f, s_i, ref, ts, pose, ranges, pointing, cand_rate,
                       cand_lat, prm, flg, work, live, n_tracks, echoes, False)  # fmt: skip
    k, best = 0, score[ranked[0]]
    for j in range(len(ranked)):
        value = score[ranked[j]]
        if value != value:
            return ranked[j]
        if value > best:
            k, best = j, value
    return ranked[k]


@njit(cache=True, _nrt=False)
def _transition(s_f, s_i, triggered, threat_order, feasible, ret_ok, chosen, prm, flg):
    """New mode, choice, order, held time and hold flag of one world (see
    ``PriorityPlanner._transition``); ``threat_order`` is the order of the threatening track,
    computed only when a fresh order is taken (-1 otherwise), ``chosen`` the candidate
    :func:`_choose` picks when the world chooses again (read only then)."""
    mode, choice, order = s_i[0], s_i[1], s_i[2]
    held = s_f[4]
    engaged = (mode == AVOIDING) | (mode == STOPPED)
    start = triggered and not engaged
    still_ok = feasible[choice] and choice != flg[F_STOP]
    due = engaged and (held >= prm[P_MIN_HOLD] or not still_ok)
    rechoose = start or due
    new_order = threat_order if rechoose and triggered else order
    new_choice = chosen if rechoose else choice
    changed = rechoose and (new_choice != choice or start)
    new_held = 0.0 if changed else held + prm[P_DT]
    new_mode = mode
    if rechoose:
        new_mode = STOPPED if new_choice == flg[F_STOP] else AVOIDING
    if engaged and not triggered and ret_ok and held >= prm[P_MIN_HOLD]:
        new_mode = RETURNING
    back = abs(s_f[2]) < 0.005 and abs(s_f[3]) < 0.02
    if new_mode == RETURNING and back and abs(s_f[1] - 1.0) < 0.02:
        new_mode = TRACKING
    hold = new_mode == RETURNING and not ret_ok
    return new_mode, new_choice, new_order, new_held, hold


@njit(cache=True, _nrt=False)
def _advance(w, s_f, mode, choice, hold, base, ux, uy, nx, ny, ret_lat, cand_rate, cand_lat,
             prm, ref_vel, new_f, out_ref):  # fmt: skip
    """Drive rate and offset toward the mode's targets; the new float state into row w of
    new_f (N, 4) and the reference pose, velocity and acceleration into row w of out_ref
    (N, 9)."""
    speed, dt = prm[P_SPEED], prm[P_DT]
    if mode == AVOIDING:
        target_rate, target_lat = cand_rate[choice], cand_lat[choice] * speed
    else:
        target_rate, target_lat = (0.0 if mode == STOPPED else 1.0), 0.0
    if mode == RETURNING and not hold:
        target_lat = ret_lat
    rate = s_f[1] + _clip(target_rate - s_f[1], -prm[P_DV_RATE], prm[P_DV_RATE])
    lat = s_f[3] + _clip(target_lat - s_f[3], -prm[P_DV], prm[P_DV])
    offset = s_f[2]
    if mode == TRACKING:
        offset, lat, rate = 0.0, 0.0, 1.0
    x, y, th, bvx, bvy, bom = base
    vx, vy, om = bvx * rate, bvy * rate, bom * rate
    vx += lat * nx - offset * om * ux
    vy += lat * ny - offset * om * uy
    out_ref[w, 0], out_ref[w, 1], out_ref[w, 2] = x + offset * nx, y + offset * ny, th
    out_ref[w, 3], out_ref[w, 4], out_ref[w, 5] = vx, vy, om
    out_ref[w, 6] = (vx - ref_vel[w, 0]) / dt
    out_ref[w, 7] = (vy - ref_vel[w, 1]) / dt
    out_ref[w, 8] = (om - ref_vel[w, 2]) / dt
    new_f[w, 0], new_f[w, 1] = s_f[0] + rate * dt, rate
    new_f[w, 2], new_f[w, 3] = offset + lat * dt, lat


@njit(cache=True, _nrt=False)
def _live(obj, n_obj, index):
    """The indices of the valid objects among the first n_obj into index (n_obj,), and their
    count: the loops over objects visit only those (no one reads an invalid object's
    numbers)."""
    n = 0
    for o in range(n_obj):
        if obj[o, 4] != 0.0:
            index[n] = o
            n += 1
    return n


@njit(cache=True, _nrt=False, inline="always")
def _evaluate(w, s_f, s_i, engaged, ref, ts, pose, ranges, pointing, cand_rate, cand_lat, age,
              prm, flg, work, live, n_tracks, mx, my):  # fmt: skip
    """What the trigger and a kept choice read, for world w: going straight on, the way back,
    the current course (and the current choice) evaluated; returns (way back free, triggered,
    threatening track, an echo near). The other candidates are evaluated only if the world
    chooses again, by :func:`_choose` as it reaches them (an option's numbers are the same
    whenever and in whatever order it is evaluated)."""
    obj, _, opt, closest, when, robot, paths, rates, feasible, score, now, scratch = work[:12]
    memo, sq, need, done = work[12:16]
    c, choice = len(cand_rate), s_i[1]
    need[:], done[:] = False, False
    need[flg[F_STRAIGHT]], need[c], need[c + 1] = True, True, True
    need[choice] = need[choice] or engaged
    _predict(w, s_f, ref, ts, pose, opt, obj, live, cand_rate, cand_lat, prm[P_SPEED],
             prm[P_RETURN_SPEED], prm[P_DURATION], prm[P_HORIZON], flg[F_TANGENT] != 0,
             flg[F_PATH] != 0, closest, when, robot, paths, rates, memo, sq, need,
             done)  # fmt: skip
    _now(w, pose, obj, live, now)
    echoes = flg[F_SONAR] != 0 and _echo_near(w, ranges, prm)
    ret_ok = _option_ok(w, c, s_f, s_i, pose, ranges, pointing, opt, obj, live, n_tracks,
                        closest, cand_lat, prm, flg, feasible, score, now, echoes)  # fmt: skip
    if engaged:
        _option_ok(w, choice, s_f, s_i, pose, ranges, pointing, opt, obj, live, n_tracks,
                   closest, cand_lat, prm, flg, feasible, score, now, echoes)  # fmt: skip
    triggered, threat = _triggered(w, pose, mx, my, obj, n_tracks, closest, when, age,
                                   prm, flg, scratch)  # fmt: skip
    return ret_ok, triggered, threat, echoes


@njit(cache=True, _nrt=False, inline="always")
def _plan_world(w, s_f, s_i, ref, points, ts, pose, track_id, n_readings, position, velocity,
                cov, age, extra, ranges, mount, pointing, cand_rate, cand_lat, orders, prm, flg,
                work, ref_vel, new_f, out_ref, out_u):  # fmt: skip
    """One world's tick into row w of out_f, out_ref and out_u; returns the new mode, choice,
    order, held time and hold flag."""
    obj, dirn, opt, feasible, memo = work[0], work[1], work[2], work[8], work[12]
    base = sample_at(ref, s_f[0])
    bx, by, th, bvx, bvy, _ = base
    mx, my = path_direction_at(bvx, bvy, th)
    ux, uy = (math.cos(th), math.sin(th)) if flg[F_TANGENT] != 0 else (mx, my)
    memo[0, 0], memo[0, 1], memo[0, 2], memo[0, 3], memo[0, 4] = s_f[0], bx, by, ux, uy
    nx, ny = -uy, ux
    n_tracks = track_id.shape[1]
    _threats(w, track_id, n_readings, position, velocity, cov, extra, prm, flg, mx, my, obj,
             dirn)  # fmt: skip
    n_obj = n_tracks
    if flg[F_ECHO_POINTS] != 0 and flg[F_SONAR] != 0:
        _echoes(w, pose, ranges, mount, pointing, prm, obj, n_tracks)
        n_obj += len(mount)
    top = prm[P_RETURN_SPEED]
    ret_lat = -_sign(s_f[2]) * _npmin(top, abs(s_f[2]) * top / 0.1)
    _options(bvx, bvy, nx, ny, s_f[1], s_f[3], ret_lat, cand_rate, cand_lat, prm[P_SPEED], opt)
    engaged = s_i[0] == AVOIDING or s_i[0] == STOPPED
    index = work[16]
    live = index[: _live(obj, n_obj, index)]
    if s_i[0] == TRACKING and len(live) == 0:
        # nothing to avoid and nothing engaged: no trigger, and neither the options'
        # feasibility nor the way back is read by the transition (the same result, sooner)
        ret_ok, triggered, threat, echoes = False, False, 0, False
    else:
        ret_ok, triggered, threat, echoes = _evaluate(
            w, s_f, s_i, engaged, ref, ts, pose, ranges, pointing, cand_rate, cand_lat, age,
            prm, flg, work, live, n_tracks, mx, my,
        )  # fmt: skip
    due = engaged and (s_f[4] >= prm[P_MIN_HOLD] or not feasible[s_i[1]] or s_i[1] == flg[F_STOP])
    fresh = triggered and (not engaged or due)
    out = s_f[2] if s_i[2] % 2 == 1 else -s_f[2]  # the offset out on the order's side
    held = s_i[2] if engaged and out >= prm[P_SIDE_HOLD] else -1
    order = -1
    if fresh:
        order = _order_for(w, threat, pose, obj, dirn, age, points, nx, ny, prm, flg, n_tracks,
                           held)  # fmt: skip
    chosen = s_i[1]
    if (triggered and not engaged) or due:  # the world chooses again, in the order it takes
        chosen = _choose(
            order if fresh else s_i[2], orders, w, s_f, s_i, ref, ts, pose, ranges, pointing,
            cand_rate, cand_lat, prm, flg, work, live, n_tracks, echoes,
        )  # fmt: skip
    result = _transition(s_f, s_i, triggered, order, feasible, ret_ok, chosen, prm, flg)
    mode, choice, _, _, hold = result
    _advance(w, s_f, mode, choice, hold, base, ux, uy, nx, ny, ret_lat, cand_rate, cand_lat,
             prm, ref_vel, new_f, out_ref)  # fmt: skip
    out_u[w, 0], out_u[w, 1] = ux, uy
    return result


@njit(cache=True)
def _plan_span(lo, hi, progress, rate, offset, lateral, ref_vel, mode, choice, order, held,
               ref, points, ts, pose, track_id, n_readings, position, velocity, cov, age,
               extra, ranges, mount, pointing, cand_rate, cand_lat, orders, prm, flg,
               outs):  # fmt: skip
    """Worlds lo..hi-1 into their rows of outs, with one scratch of their own (a world's
    numbers do not depend on which worlds shared it before)."""
    c = len(cand_rate)
    work = _work(track_id.shape[1], len(mount) if flg[F_SONAR] != 0 else 0, c + 2, len(ts))
    s_f, s_i = np.empty(5), np.empty(3, dtype=np.int64)
    _plan_rows(
        lo, hi, progress, rate, offset, lateral, ref_vel, mode, choice, order, held, ref, points,
        ts, pose, track_id, n_readings, position, velocity, cov, age, extra, ranges, mount,
        pointing, cand_rate, cand_lat, orders, prm, flg, outs, work, s_f, s_i,
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _plan_rows(lo, hi, progress, rate, offset, lateral, ref_vel, mode, choice, order, held,
               ref, points, ts, pose, track_id, n_readings, position, velocity, cov, age,
               extra, ranges, mount, pointing, cand_rate, cand_lat, orders, prm, flg, outs,
               work, s_f, s_i):  # fmt: skip
    """The loop of :func:`_plan_span` over its worlds, with the scratch it allocated (without
    reference counting, and with :func:`_plan_world` inlined: no arguments passed per
    world)."""
    out_f, out_mode, out_choice, out_order, out_held, out_hold, out_ref, out_u = outs
    for w in range(lo, hi):
        s_f[0], s_f[1], s_f[2], s_f[3], s_f[4] = (
            progress[w], rate[w], offset[w], lateral[w], held[w],
        )  # fmt: skip
        s_i[0], s_i[1], s_i[2] = mode[w], choice[w], order[w]
        m, ch, o, h, hold = _plan_world(
            w, s_f, s_i, ref, points, ts, pose, track_id, n_readings, position, velocity, cov,
            age, extra, ranges, mount, pointing, cand_rate, cand_lat, orders, prm, flg, work,
            ref_vel, out_f, out_ref, out_u,
        )  # fmt: skip
        out_mode[w], out_choice[w], out_order[w], out_held[w], out_hold[w] = m, ch, o, h, hold


@njit(cache=True)
def plan_batch(progress, rate, offset, lateral, ref_vel, mode, choice, order, held, ref, points,
               ts, pose, track_id, n_readings, position, velocity, cov, age, extra, ranges,
               mount, pointing, cand_rate, cand_lat, orders, prm, flg):  # fmt: skip
    """One tick of N worlds (arguments as priority_compiled.CompiledTick passes them).

    Returns:
        (progress, rate, offset, lateral) (N,) each, mode (N,) int8, choice and order (N,)
        int64, held time (N,), hold flag (N,) bool, then the reference pose, velocity and
        acceleration (N, 3) each (the velocity is also the new state's reference velocity) and
        the path direction (N, 2).
    """
    n = len(progress)
    outs = _outputs(n)
    _plan_span(
        0, n, progress, rate, offset, lateral, ref_vel, mode, choice, order, held, ref, points,
        ts, pose, track_id, n_readings, position, velocity, cov, age, extra, ranges, mount,
        pointing, cand_rate, cand_lat, orders, prm, flg, outs,
    )  # fmt: skip
    return _results(outs)


@njit(cache=True, parallel=True)
def plan_batch_threads(progress, rate, offset, lateral, ref_vel, mode, choice, order, held, ref,
                       points, ts, pose, track_id, n_readings, position, velocity, cov, age,
                       extra, ranges, mount, pointing, cand_rate, cand_lat, orders, prm, flg,
                       n_spans):  # fmt: skip
    """:func:`plan_batch` with the worlds cut into n_spans contiguous spans run on numba's
    threads, each span with its own scratch. Every world runs the same code on the same
    inputs as in the serial loop and writes only its own rows, so the results are the serial
    ones bit for bit, whatever the spans and the threads."""
    n = len(progress)
    outs = _outputs(n)
    for b in prange(n_spans):
        _plan_span(
            b * n // n_spans, (b + 1) * n // n_spans, progress, rate, offset, lateral, ref_vel,
            mode, choice, order, held, ref, points, ts, pose, track_id, n_readings, position,
            velocity, cov, age, extra, ranges, mount, pointing, cand_rate, cand_lat, orders, prm,
            flg, outs,
        )  # fmt: skip
    return _results(outs)
