"""Per-encounter accounting of avoidance: extra length and extra time (the paper's Tables 2, 3).

An *encounter window* is a maximal run of control ticks in which the avoidance method is not
in its tracking mode (avoiding, returning or stopped), from the tick the avoidance triggers to
the tick the robot is back on the path. Each window is attributed to the true obstacle that
came nearest to the robot during it (obstacles are numbered from 1 like in trace.csv).

Within a window from t0 to t1, during which the robot's progress along the path reference
went from tau0 to tau1 (tau = time on the obstacle-free reference):

* extra time = (t1 - t0) - (tau1 - tau0): what the window cost against the obstacle-free run,
  which by construction is at progress tau at time tau;
* extra length = the length the robot travelled in the window minus the length the
  obstacle-free twin travelled between times tau0 and tau1.

Percentages are of the desired path's length and duration, as in the paper. Two windows less
than ``MERGE_GAP_S`` apart count as one encounter (a brief return to tracking between two
decisions about the same obstacle is not a new encounter).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.sim.recording import Recording
from mecanav.types import MODES, TRACKING

MERGE_GAP_S = 1.0
"""Windows closer than this are one encounter [s]."""


def cumulative_length(xy: np.ndarray) -> np.ndarray:
    """Arc length travelled up to each tick (T,) [m]."""
    steps = np.hypot(*np.diff(xy, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(steps)])


def windows(mode: np.ndarray, merge_gap: int = 0) -> list[tuple[int, int]]:
    """(start, end) tick indices, end inclusive, of the maximal runs of non-tracking ticks.

    Runs separated by at most ``merge_gap`` tracking ticks are merged into one.
    """
    busy = mode != TRACKING
    edges = np.diff(np.concatenate([[0], busy.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    merged: list[tuple[int, int]] = []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        if merged and a - merged[-1][1] - 1 <= merge_gap:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


def _nearest_obstacle(rec: Recording, a: int, b: int) -> int | None:
    obs = rec.channels.get("obstacles")
    if obs is None or obs.shape[2] == 0:
        return None
    active = np.asarray(rec.meta["obstacle_active"])[0]
    xy = rec.channels["state"][a : b + 1, 0, :2]
    d = np.linalg.norm(obs[a : b + 1, 0] - xy[:, None, :], axis=2)
    d = np.where(active[None, :], d, np.inf)
    return int(np.argmin(d.min(axis=0))) + 1


def encounters(rec: Recording, twin: Recording) -> list[dict[str, Any]]:
    """Extra length and time of each encounter window of ``rec`` against its twin."""
    mode = rec.channels["mode"][:, 0]
    progress = rec.channels["progress"][:, 0]
    own = cumulative_length(rec.channels["state"][:, 0, :2])
    twin_len = cumulative_length(twin.channels["state"][:, 0, :2])
    ref_len, ref_time = (
        float(rec.meta["reference_length_m"]),
        float(rec.meta["reference_duration_s"]),
    )
    out = []
    gap = round(MERGE_GAP_S / _tick(rec))
    for a, b in windows(mode, gap):
        b_end = min(b + 1, len(rec.t) - 1)  # the first tick back on the path
        travelled = own[b_end] - own[a]
        twin_travel = np.interp(progress[b_end], twin.t, twin_len) - np.interp(
            progress[a], twin.t, twin_len
        )
        extra_len = float(travelled - twin_travel)
        extra_time = float((rec.t[b_end] - rec.t[a]) - (progress[b_end] - progress[a]))
        modes = mode[a : b_end + 1]
        out.append({
            "obstacle": _nearest_obstacle(rec, a, b_end),
            "t_start_s": float(rec.t[a]),
            "t_end_s": float(rec.t[b_end]),
            "extra_length_m": extra_len,
            "extra_length_pct": 100.0 * extra_len / ref_len,
            "extra_time_s": extra_time,
            "extra_time_pct": 100.0 * extra_time / ref_time,
            "stopped_s": float(np.count_nonzero(modes == MODES.index("stopped")) * _tick(rec)),
        })  # fmt: skip
    return out


def _tick(rec: Recording) -> float:
    return float(rec.meta["control_period_s"])


def mode_time(rec: Recording) -> dict[str, float]:
    """Seconds spent in each mode."""
    if "mode" not in rec.channels:
        return {}
    mode = rec.channels["mode"][:, 0]
    return {name: float(np.count_nonzero(mode == i) * _tick(rec)) for i, name in enumerate(MODES)}


def extra_totals(summary: dict[str, Any], twin_summary: dict[str, Any] | None) -> dict[str, Any]:
    """extra_length_m/_pct and extra_time_s/_pct of a run against its twin (None without one)."""
    if twin_summary is None:
        return {
            "extra_length_m": None,
            "extra_length_pct": None,
            "extra_time_s": None,
            "extra_time_pct": None,
        }
    dl = summary["path_length_m"] - twin_summary["path_length_m"]
    dt = summary["duration_s"] - twin_summary["duration_s"]
    return {
        "extra_length_m": dl,
        "extra_length_pct": 100.0 * dl / summary["reference_length_m"],
        "extra_time_s": dt,
        "extra_time_pct": 100.0 * dt / summary["reference_duration_s"],
    }
