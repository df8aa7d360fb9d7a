"""The metrics of one benchmark episode: pure functions over a recorded run and its twin.

The run is one world (N = 1) cut at its arrival (or at its time limit); the twin is the
obstacle-free run of the same robot, method and perception from the same start. Definitions,
in the order of :data:`EPISODE_METRICS`:

* ``success``: the goal was reached within the time limit without any contact;
* ``collided``: some tick had an edge-to-edge distance below 0 to an obstacle;
* ``contacts``: the number of separate contact episodes (runs of ticks in contact);
* ``timeout``: the goal was not reached within the time limit (with or without contact);
* ``time_to_goal_s``: time of arrival (None when the goal was not reached);
* ``path_length_m``: length travelled until arrival or the time limit;
* ``path_length_ratio``, ``extra_length_m``, ``extra_time_s``: against the twin, when both
  reached the goal (None otherwise);
* ``min_clearance_m``: smallest edge-to-edge distance to any obstacle (None without obstacles);
* ``danger_time_s``: time spent closer than ``DANGER_M`` edge to edge (CrowdNav's frequency of
  being in danger, as a time);
* ``jerk_m2_s6``: mean squared jerk of the position, from the velocities at the control ticks;
* ``time_stopped_s``: time slower than ``STOPPED_M_S`` after the robot first moved;
* ``encounters``: the number of encounter windows (runs of ticks the avoidance method spends
  outside its tracking mode, merged as the per-encounter accounting merges them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.metrics.encounters import MERGE_GAP_S, windows
from mecanav.metrics.run_metrics import clearances, contact_episodes, path_length
from mecanav.sim.recording import Recording

DANGER_M = 0.2
"""Edge-to-edge distance below which the robot counts as in danger [m]."""
STOPPED_M_S = 0.02
"""Speed below which the robot counts as stopped [m/s]."""

EPISODE_CHANNELS = ("state", "obstacles", "mode")
"""The recorded channels :func:`episode_metrics` reads (a run recording only these gives the
same metrics)."""

EPISODE_METRICS: tuple[tuple[str, str, str], ...] = (
    ("success", "bool", "goal reached within the time limit, no contact"),
    ("collided", "bool", "some contact (edge-to-edge distance < 0)"),
    ("contacts", "int", "separate contact episodes"),
    ("timeout", "bool", "goal not reached within the time limit"),
    ("time_to_goal_s", "float", "time of arrival [s]"),
    ("path_length_m", "float", "length travelled [m]"),
    ("path_length_ratio", "float", "path length / the obstacle-free run's"),
    ("extra_length_m", "float", "path length - the obstacle-free run's [m]"),
    ("extra_time_s", "float", "time to goal - the obstacle-free run's [s]"),
    ("min_clearance_m", "float", "smallest edge-to-edge distance to an obstacle [m]"),
    ("danger_time_s", "float", f"time closer than {DANGER_M} m edge to edge [s]"),
    ("jerk_m2_s6", "float", "mean squared jerk of the position [m²/s⁶]"),
    ("time_stopped_s", "float", f"time slower than {STOPPED_M_S} m/s after starting [s]"),
    ("encounters", "int", "encounter windows of the avoidance method"),
)
"""(name, type, definition) of every metric of a benchmark row."""


def _tick_s(rec: Recording) -> float:
    return float(rec.meta["control_period_s"])


def mean_squared_jerk(rec: Recording) -> float:
    """Mean of |d³p/dt³|² over the run from the velocities at the control ticks [m²/s⁶]."""
    v = rec.channels["state"][:, 0, 3:5]
    if len(v) < 3:
        return 0.0
    dt = _tick_s(rec)
    jerk = np.diff(v, n=2, axis=0) / (dt * dt)
    return float(np.mean(np.sum(jerk * jerk, axis=1)))


def time_stopped(rec: Recording, threshold_m_s: float = STOPPED_M_S) -> float:
    """Time below ``threshold_m_s`` from the first tick above it to the end of the run [s]."""
    v = rec.channels["state"][:, 0, 3:5]
    slow = np.hypot(v[:, 0], v[:, 1]) < threshold_m_s
    if slow.all():
        return 0.0
    first = int(np.argmin(slow))
    return float(np.count_nonzero(slow[first:]) * _tick_s(rec))


def encounter_count(rec: Recording) -> int:
    """Encounter windows of the run (0 without a recorded mode)."""
    if "mode" not in rec.channels:
        return 0
    gap = round(MERGE_GAP_S / _tick_s(rec))
    return len(windows(rec.channels["mode"][:, 0], gap))


def _finished(rec: Recording) -> tuple[bool, float]:
    """(reached the goal, time of arrival or of the last tick) of a one-world run."""
    return bool(rec.reached_goal[0]), float(rec.t[int(rec.arrival_index[0])])


def episode_metrics(rec: Recording, twin: Recording | None) -> dict[str, Any]:
    """The metrics of one episode (see the module docstring), keyed as EPISODE_METRICS.

    Args:
        rec: The episode's run, one world cut at its arrival (``Recording.world(i)``).
        twin: The obstacle-free run from the same start, one world; None leaves the
            comparisons to it None.

    Raises:
        ValueError: if ``rec`` holds more than one world.
    """
    if rec.n_worlds != 1:
        raise ValueError("episode_metrics: expects one world; use rec.world(i)")
    reached, t_end = _finished(rec)
    clear = clearances(rec)
    collided = bool(clear is not None and np.any(clear < 0))
    length = path_length(rec.channels["state"][:, 0, :2])
    out: dict[str, Any] = {
        "success": reached and not collided,
        "collided": collided,
        "contacts": contact_episodes(clear),
        "timeout": not reached,
        "time_to_goal_s": t_end if reached else None,
        "path_length_m": length,
        "path_length_ratio": None,
        "extra_length_m": None,
        "extra_time_s": None,
        "min_clearance_m": None if clear is None else float(clear.min()),
        "danger_time_s": 0.0
        if clear is None
        else float(np.count_nonzero(clear < DANGER_M) * _tick_s(rec)),
        "jerk_m2_s6": mean_squared_jerk(rec),
        "time_stopped_s": time_stopped(rec),
        "encounters": encounter_count(rec),
    }
    if twin is not None and reached:
        twin_reached, twin_t = _finished(twin)
        twin_length = path_length(twin.channels["state"][:, 0, :2])
        if twin_reached and twin_length > 0:
            out["path_length_ratio"] = length / twin_length
            out["extra_length_m"] = length - twin_length
            out["extra_time_s"] = t_end - twin_t
    return out
