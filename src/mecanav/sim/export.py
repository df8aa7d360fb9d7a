"""Write a recorded world to files: the trace, the sensor's readings and the tracks (CSV), and
run.json.

trace.csv has, after the obstacles' and the estimated pose's columns, the controller's believed
wheel effectiveness ``health1``-``health4`` and the active faults (``faults``, ``;``-joined
labels) when the run has faults or the controller corrected a wheel.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.sensing.base import Readings
from mecanav.sim.faults import active_labels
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
    est = rec.channels.get("pose_est")
    if est is not None:  # the dead-reckoned pose perception and planning used
        cols += ["x_est", "y_est", "theta_est"]
        parts.append(est[:, 0])
    health = rec.channels.get("wheel_health")
    if health is not None and (_fault_specs(rec) or np.any(health < 1.0)):
        cols += ["health1", "health2", "health3", "health4"]
        parts.append(health[:, 0])
    return cols, np.hstack(parts)


def _fault_specs(rec: Recording) -> tuple:
    """The faults of a one-world recording (empty without)."""
    specs = rec.meta.get("faults")
    return tuple(specs[0]) if specs else ()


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
    specs = _fault_specs(rec)
    if specs:
        cols = [*cols, "faults"]
        labels = active_labels(specs, rec.t)
        values = [[*row, f] for row, f in zip(values, labels, strict=True)]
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
    """tracks.csv: one row per live track per tick (t, track_id, x, y, vx, vy, direction, and
    the position covariance cov_xx, cov_xy, cov_yy [m²], empty for trackers without one)."""
    if "track_id" not in rec.channels:
        return None
    ids = rec.channels["track_id"][:, 0]
    pos, vel = rec.channels["track_pos"][:, 0], rec.channels["track_vel"][:, 0]
    direction = rec.channels["track_dir"][:, 0]
    cov = rec.channels.get("track_cov")
    cov = np.full((*ids.shape, 2, 2), np.nan) if cov is None else cov[:, 0]
    names = {1: "right_to_left", -1: "left_to_right", 0: "unknown"}
    ticks, slots = np.nonzero(ids >= 0)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["t", "track_id", "x", "y", "vx", "vy", "direction", "cov_xx", "cov_xy", "cov_yy"]
        )
        for k, j in zip(ticks.tolist(), slots.tolist(), strict=True):
            c = cov[k, j]
            w.writerow([
                f"{rec.t[k]:.6g}", int(ids[k, j]), f"{pos[k, j, 0]:.6g}", f"{pos[k, j, 1]:.6g}",
                f"{vel[k, j, 0]:.6g}", f"{vel[k, j, 1]:.6g}", names[int(direction[k, j])],
                _fmt(c[0, 0]), _fmt(c[0, 1]), _fmt(c[1, 1]),
            ])  # fmt: skip
    return path


RUN_FILE_VERSION = 1
"""Version of the layout of run.json."""


def run_description(rec: Recording) -> dict[str, Any]:
    """What run.json holds: the facts a reader of the CSV files needs to draw or replay them.

    Robot geometry, the desired path (the obstacle-free reference, sampled every 0.1 s), the
    obstacles' radii, the sonar layout and model limits, the clock; SI units, angles in radians.
    """
    meta = rec.meta
    params = meta.get("robot_params")
    desc: dict[str, Any] = {
        "version": RUN_FILE_VERSION,
        "control_period_s": float(meta["control_period_s"]),
        "dt_s": float(meta["dt_s"]),
        "robot": {"radius_m": float(meta["robot_radius_m"])},
        "waypoints_m": np.asarray(meta["reference_points_m"], dtype=float).tolist(),
    }
    if params is not None:
        desc["robot"] |= {
            "wheel_radius_m": params.wheel_radius_m,
            "half_wheelbase_m": params.half_wheelbase_m,
            "half_track_m": params.half_track_m,
        }
    ref = meta.get("reference")
    if ref is not None:
        n = max(2, int(np.ceil(ref.duration_s / 0.1)) + 1)
        pose = ref.sample(np.linspace(0.0, ref.duration_s, n)).pose
        desc["desired_path_m"] = np.round(pose[:, :2], 6).tolist()
    if "obstacle_radius_m" in meta:
        desc["obstacles"] = {
            "radius_m": np.asarray(meta["obstacle_radius_m"])[0].tolist(),
            "active": np.asarray(meta["obstacle_active"])[0].astype(bool).tolist(),
        }
    sonar = meta.get("sonar_config")
    if sonar is not None:
        layout = sonar.layout
        desc["sonar"] = {
            "fov_rad": float(np.deg2rad(sonar.fov_deg)),
            "range_min_m": sonar.range_min_m,
            "range_max_m": sonar.range_max_m,
            "cycle_s": sonar.cycle_s,
            "mount_radius_m": layout.mount_radius_m,
            "mount_angle_rad": list(layout.mount_angle_rad),
            "pointing_angle_rad": list(layout.pointing_angle_rad),
        }
    return desc


def write_run_json(rec: Recording, path: Path) -> Path:
    """Write run.json (see :func:`run_description`): one top-level key a line."""
    items = [f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in run_description(rec).items()]
    path.write_text("{\n" + ",\n".join(items) + "\n}\n")
    return path
