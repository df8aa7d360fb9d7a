"""Write a recorded world to CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from mecanav.sim.recording import Recording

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


def write_trace_csv(rec: Recording, path: Path) -> Path:
    """Write trace.csv (one row per control tick) for one world."""
    cols, rows = trace_table(rec)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(np.round(rows, 9).tolist())
    return path
