"""Compiled sampling of a timed reference at one time, for compiled planners.

:func:`sample_at` evaluates :meth:`TimedPolyline.sample` for a single time from the flat array
of :meth:`TimedPolyline.packed`, with the same formulas in the same order. It differs from the
numpy sampler only by rounding (about 1e-16 relative): the numpy sampler sums the vertex terms
with a matrix product and takes powers with numpy's own routines. The scalar functions are
compiled without numba's reference counting (``_nrt=False``: they allocate nothing), so that
a compiled planner's calls do not count the packed array up and down each time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

HEAD = 8
"""Entries of the packed array before the vertex times."""


@njit(cache=True, _nrt=False)
def wrap(angle: float) -> float:
    """An angle wrapped to (-pi, pi], as mecanav.model.kinematics.wrap_angle."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


@njit(cache=True, _nrt=False)
def _clip01(u: float) -> float:
    return min(max(u, 0.0), 1.0)


@njit(cache=True, _nrt=False)
def _position(ref: np.ndarray, t: float) -> tuple[float, float, float, float, float, float]:
    """Position, velocity and acceleration (x, y each) at time t."""
    blend, p = ref[0], int(ref[4])
    x, y, vx, vy, ax, ay, sx, sy = ref[6], ref[7], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    px, py = 0.0, 0.0
    for j in range(p):
        tv, dx, dy = ref[HEAD + j], ref[HEAD + p + j], ref[HEAD + 2 * p + j]
        u = (t - tv) / blend + 0.5
        uc = _clip01(u)
        sigma = uc * uc * (3.0 - 2.0 * uc)
        integral = uc * uc * uc - 0.5 * (uc * uc * (uc * uc))
        dsigma = 6.0 * uc * (1.0 - uc) if 0.0 < u < 1.0 else 0.0
        a = integral * blend
        sx += a * dx
        sy += a * dy
        late = t - tv - 0.5 * blend if u > 1.0 else 0.0
        px += late * dx
        py += late * dy
        vx += sigma * dx
        vy += sigma * dy
        ax += dsigma / blend * dx
        ay += dsigma / blend * dy
    return (x + sx) + px, (y + sy) + py, vx, vy, ax, ay


@njit(cache=True, _nrt=False, inline="always")
def _heading(ref: np.ndarray, t: float) -> tuple[float, float, float]:
    """Desired heading, its rate and acceleration at time t."""
    if ref[3] != 0.0:
        return ref[2], 0.0, 0.0
    h, p, k = ref[1], int(ref[4]), int(ref[5])
    start = HEAD + 3 * p
    th, om, al = 0.0, 0.0, 0.0
    for j in range(k):
        turn, t_turn = ref[start + j], ref[start + k + j]
        u = (t - t_turn) / h + 0.5
        uc = _clip01(u)
        inside = 0.0 < u < 1.0
        s = uc * uc * uc * (10.0 - 15.0 * uc + 6.0 * uc * uc)
        ds = 30.0 * (uc * uc) * ((1.0 - uc) * (1.0 - uc)) if inside else 0.0
        dds = 60.0 * uc * (1.0 - uc) * (1.0 - 2.0 * uc) if inside else 0.0
        th += s * turn
        om += ds / h * turn
        al += dds / (h * h) * turn
    return wrap(ref[2] + th), om, al


@njit(cache=True, _nrt=False, inline="always")
def sample_at(ref: np.ndarray, t: float) -> tuple[float, float, float, float, float, float]:
    """Pose (x, y, theta) and velocity (vx, vy, omega) of the packed reference at time t."""
    x, y, vx, vy, _, _ = _position(ref, t)
    th, om, _ = _heading(ref, t)
    return x, y, th, vx, vy, om


@njit(cache=True)
def sample_many(ref: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(K, 9) pose, velocity and acceleration at times t (K,) (for tests against numpy)."""
    out = np.empty((len(t), 9))
    for i in range(len(t)):
        x, y, vx, vy, ax, ay = _position(ref, t[i])
        th, om, al = _heading(ref, t[i])
        out[i] = (x, y, th, vx, vy, om, ax, ay, al)
    return out


@njit(cache=True, _nrt=False)
def path_direction_at(vx: float, vy: float, heading: float) -> tuple[float, float]:
    """Unit direction of a velocity, or of the heading where the speed is ~0."""
    speed = math.hypot(vx, vy)
    if speed > 1e-6:
        return vx / speed, vy / speed
    return math.cos(heading), math.sin(heading)
