"""Write a recorded world to CSV: the trace, the sensor's readings and the tracks."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from mecanav.sensing.base import Readings
from mecanav.sim.recording import Recording
from mecanav.types import MODES

TRACE_COLUMNS = (
    "t", "x", "y", "theta", "vx", "vy", "omega", "x_ref", "y_ref", "theta_ref",
    "w1", "w2", "w3", "w4", "tau1", "tau2", "tau3", "tau4",
)  # fmt: skip


def trace_table(rec: Recording) -> tuple[list[str], np.ndarray]:
    """Column names and rows (T, C) of trace.csv for one world."""
    cols = list(TRACE_COLUMNS)
    parts = [
        rec.t[:, None],
        rec.channels["state"][:, 0],
        rec.channels["ref"][:, 0],
        rec.channels["wheel_speed"][:, 0],
        rec.channels["torque"][:, 0],
    ]
    obs = rec.channels.get("obstacles")
    if obs is not None:
        for j in range(obs.shape[2]):
            cols += [f"obs{j + 1}_x", f"obs{j + 1}_y"]
            parts.append(obs[:, 0, j])
    return cols, np.hstack(parts)


def _mode_names(rec: Recording) -> list[str] | None:
    if "mode" not in rec.channels:
        return None
    return [MODES[int(m)] for m in rec.channels["mode"][:, 0]]


def write_trace_csv(rec: Recording, path: Path) -> Path:
    """Write trace.csv (one row per control tick) for one world."""
    cols, rows = trace_table(rec)
    modes = _mode_names(rec)
    values = np.round(rows, 9).tolist()
    if modes is not None:
        cols = [*cols, "mode"]
        values = [[*row, m] for row, m in zip(values, modes, strict=True)]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(values)
    return path


def _fmt(value: float) -> str:
    return "" if not np.isfinite(value) else f"{value:.6g}"


def write_sonar_csv(rec: Recording, path: Path) -> Path | None:
    """sonar.csv: one row per reading (t, sensor, range_m empty for no echo, robot x, y, theta).

    The readings are the channels :class:`mecanav.sensing.base.Readings` records; None (and no
    file) for a run without them.
    """
    if Readings.RANGES_CHANNEL not in rec.channels:
        return None
    ranges = rec.channels[Readings.RANGES_CHANNEL][:, 0]
    fired = rec.channels[Readings.FIRED_CHANNEL][:, 0]
    pose = rec.channels["state"][:, 0, :3]
    ticks, sensors = np.nonzero(fired)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "sensor", "range_m", "x", "y", "theta"])
        for k, s in zip(ticks.tolist(), sensors.tolist(), strict=True):
            x, y, th = pose[k]
            w.writerow(
                [f"{rec.t[k]:.6g}", s + 1, _fmt(ranges[k, s]), f"{x:.6g}", f"{y:.6g}", f"{th:.6g}"]
            )
    return path


def write_tracks_csv(rec: Recording, path: Path) -> Path | None:
    """tracks.csv: one row per live track per tick (t, track_id, x, y, vx, vy, direction)."""
    if "track_id" not in rec.channels:
        return None
    ids = rec.channels["track_id"][:, 0]
    pos, vel = rec.channels["track_pos"][:, 0], rec.channels["track_vel"][:, 0]
    direction = rec.channels["track_dir"][:, 0]
    names = {1: "right_to_left", -1: "left_to_right", 0: "unknown"}
    ticks, slots = np.nonzero(ids >= 0)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "track_id", "x", "y", "vx", "vy", "direction"])
        for k, j in zip(ticks.tolist(), slots.tolist(), strict=True):
            w.writerow([
                f"{rec.t[k]:.6g}", int(ids[k, j]), f"{pos[k, j, 0]:.6g}", f"{pos[k, j, 1]:.6g}",
                f"{vel[k, j, 0]:.6g}", f"{vel[k, j, 1]:.6g}", names[int(direction[k, j])],
            ])  # fmt: skip
    return path
