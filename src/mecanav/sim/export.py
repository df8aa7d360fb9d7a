"""Write a recorded world to files: the trace, the sensor's readings and the tracks (CSV), and
run.json.

trace.csv has, after the obstacles' and the estimated pose's columns, the controller's believed
wheel effectiveness ``health1``-``health4`` and the active faults (``faults``, ``;``-joined
labels) when the run has faults or the controller corrected a wheel.
"""

from __future__ import annotations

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
    columns: list[tuple[str, Any]] = [("%r", np.round(rows, 9))]
    modes = _mode_names(rec)
    if modes is not None:
        cols = [*cols, "mode"]
        columns.append(("%s", _quoted(modes)))
    specs = _fault_specs(rec)
    if specs:
        cols = [*cols, "faults"]
        columns.append(("%s", _quoted(active_labels(specs, rec.t))))
    _write_csv(path, cols, columns)
    return path


def _quoted(fields: list[str]) -> list[str]:
    """Text fields as :mod:`csv`'s writer writes them (its minimal quoting: a field holding
    a comma, a quote or a line break is quoted, its quotes doubled)."""
    done = {}
    for f in set(fields):
        quote = any(c in f for c in ',"\r\n')
        done[f] = '"' + f.replace('"', '""') + '"' if quote else f
    return [done[f] for f in fields]


def _g6(values: np.ndarray, blank: bool = False) -> np.ndarray:
    """Each value as ``f"{v:.6g}"`` (an object array of str); with ``blank``, "" for a value
    that is not finite."""
    v = np.asarray(values, dtype=float).ravel()
    text = np.array((("%.6g\n" * v.size) % tuple(v.tolist())).split("\n")[:-1], dtype=object)
    if blank:
        text[~np.isfinite(v)] = ""
    return text


def _write_csv(path: Path, header: list[str], columns: list[tuple[str, Any]]) -> None:
    """Write a CSV file with the bytes of :mod:`csv`'s writer (its ``"\\r\\n"`` line ends):
    the header, then rows made of ``columns`` side by side, each a printf format and (T,)
    values or (T, C) ones: ``"%r"`` for floats (csv writes their repr), ``"%d"`` for
    integers, ``"%s"`` for text quoted already (:func:`_quoted`)."""
    n = len(columns[0][1])
    parts = [np.asarray(v, dtype=object) for _, v in columns]
    parts = [v.reshape(n, v.shape[1] if v.ndim == 2 else 1) for v in parts]
    row = ",".join([f for (f, _), v in zip(columns, parts, strict=True) for _ in range(v.shape[1])])
    table = np.hstack(parts) if len(parts) > 1 else parts[0]
    lines = ",".join(_quoted(header)) + "\r\n" + (row + "\r\n") * n % tuple(table.ravel().tolist())
    with path.open("w", newline="") as fh:
        fh.write(lines)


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
    columns = [
        ("%s", _g6(rec.t)[ticks]),
        ("%d", (sensors + 1).tolist()),
        ("%s", _g6(ranges[ticks, sensors], blank=True)),
        ("%s", _g6(pose[:, :3]).reshape(-1, 3)[ticks]),
    ]
    _write_csv(path, ["t", "sensor", "range_m", "x", "y", "theta"], columns)
    return path


DIRECTION_NAMES = {1: "right_to_left", -1: "left_to_right", 0: "unknown"}
"""tracks.csv's ``direction`` of each crossing direction code."""


def track_channels(
    rec: Recording,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World 0's track table per tick: ids (T, K), positions and velocities (T, K, 2) [m, m/s],
    direction codes (T, K) and position covariances (T, K, 2, 2) [m²] (NaN without one)."""
    ids = rec.channels["track_id"][:, 0]
    pos, vel = rec.channels["track_pos"][:, 0], rec.channels["track_vel"][:, 0]
    direction = rec.channels["track_dir"][:, 0]
    cov = rec.channels.get("track_cov")
    cov = np.full((*ids.shape, 2, 2), np.nan) if cov is None else cov[:, 0]
    return ids, pos, vel, direction, cov


def write_tracks_csv(rec: Recording, path: Path) -> Path | None:
    """tracks.csv: one row per live track per tick (t, track_id, x, y, vx, vy, direction, and
    the position covariance cov_xx, cov_xy, cov_yy [m²], empty for trackers without one)."""
    if "track_id" not in rec.channels:
        return None
    ids, pos, vel, direction, cov = track_channels(rec)
    names = DIRECTION_NAMES
    ticks, slots = np.nonzero(ids >= 0)
    live_cov = cov[ticks, slots]
    columns = [
        ("%s", _g6(rec.t)[ticks]),
        ("%d", ids[ticks, slots].astype(np.int64).tolist()),
        ("%s", _g6(np.hstack([pos[ticks, slots], vel[ticks, slots]])).reshape(-1, 4)),
        ("%s", [names[d] for d in direction[ticks, slots].astype(np.int64).tolist()]),
        ("%s", _g6(live_cov[:, [0, 0, 1], [0, 1, 1]], blank=True).reshape(-1, 3)),
    ]
    header = ["t", "track_id", "x", "y", "vx", "vy", "direction", "cov_xx", "cov_xy", "cov_yy"]
    _write_csv(path, header, columns)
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
