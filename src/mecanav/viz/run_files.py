"""Read a run folder back: trace.csv, sonar.csv, tracks.csv, summary.json and run.json.

Animations and exports are drawn only from what a run wrote, never from a live simulation;
this module turns those files into arrays (SI units, world frame, one row per tick, reading or
track row). A missing echo is NaN, a missing covariance NaN.
"""

from __future__ import annotations

import csv
import json
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REQUIRED_FILES = ("trace.csv", "summary.json", "run.json")
"""Files every run folder holds; sonar.csv and tracks.csv only when the run had sonars."""


def temp_beside(path: Path) -> Path:
    """A fresh hidden name in ``path``'s folder with its suffix, to write a file under before
    renaming it into place (so that no half-written file ever carries the final name)."""
    return path.with_name(f".{path.stem}-{secrets.token_hex(4)}.tmp{path.suffix}")


class OutputPathError(ValueError):
    """An output path that cannot be written: a folder, or under something that is not one."""


def prepare_output(path: Path) -> None:
    """Check that a file can be written at ``path`` and create its missing folders.

    Raises:
        OutputPathError: if ``path`` is a folder or one of its parents is not a folder.
    """
    if path.is_dir():
        raise OutputPathError(f"{path}: is a folder; give a file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputPathError(f"{path}: cannot write ({parent} is not a folder)")
    path.parent.mkdir(parents=True, exist_ok=True)


class RunFilesError(ValueError):
    """A folder that is not a readable run folder (missing, incomplete or malformed)."""


@dataclass(frozen=True)
class SonarReadings:
    """sonar.csv: R readings in firing order.

    Attributes:
        t_s: (R,) time of each reading [s].
        sensor: (R,) 1-based sensor number.
        range_m: (R,) measured range [m], NaN for no echo.
        pose: (R, 3) robot pose (x, y, theta) at the reading [m, m, rad].
    """

    t_s: np.ndarray
    sensor: np.ndarray
    range_m: np.ndarray
    pose: np.ndarray


@dataclass(frozen=True)
class TrackRows:
    """tracks.csv: one row per live track per tick.

    Attributes:
        t_s: (M,) tick time [s].
        track_id: (M,) track identifier.
        position_m: (M, 2) estimated obstacle centre [m].
        velocity_m_s: (M, 2) estimated velocity [m/s].
        direction: (M,) crossing direction name.
        cov_m2: (M, 3) position covariance xx, xy, yy [m²], NaN when the tracker keeps none.
    """

    t_s: np.ndarray
    track_id: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    direction: np.ndarray
    cov_m2: np.ndarray


@dataclass(frozen=True)
class RunFiles:
    """Everything a run folder records, as arrays.

    Attributes:
        folder: The run folder.
        t_s: (T,) tick times [s].
        pose: (T, 3) true robot pose x, y, theta [m, m, rad], world (map) frame.
        velocity: (T, 3) world-frame xdot, ydot, thetadot [m/s, m/s, rad/s].
        ref_pose: (T, 3) pose the controller tracked at each tick.
        pose_est: (T, 3) dead-reckoned pose, or None when the run used the true pose.
        mode: (T,) planner mode names, or None.
        obstacles: (T, K, 2) true obstacle centres [m], or None.
        sonar: The readings, or None for a run without sonars.
        tracks: The track rows, or None.
        summary: summary.json.
        meta: run.json (robot, desired path, obstacle radii, sonar layout and limits).
    """

    folder: Path
    t_s: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    ref_pose: np.ndarray
    pose_est: np.ndarray | None
    mode: np.ndarray | None
    obstacles: np.ndarray | None
    sonar: SonarReadings | None
    tracks: TrackRows | None
    summary: dict[str, Any]
    meta: dict[str, Any]

    @property
    def n_ticks(self) -> int:
        """T, the number of recorded ticks."""
        return int(self.t_s.shape[0])

    @property
    def name(self) -> str:
        """The scenario name (the folder name when the summary has none)."""
        return str(self.summary.get("name") or self.folder.name)

    @property
    def robot_radius_m(self) -> float:
        """Body radius [m]."""
        return float(self.meta["robot"]["radius_m"])

    @property
    def obstacle_radius_m(self) -> np.ndarray:
        """(K,) obstacle radii [m] (empty without obstacles)."""
        return np.asarray(self.meta.get("obstacles", {}).get("radius_m", []), dtype=float)

    @property
    def obstacle_active(self) -> np.ndarray:
        """(K,) whether each obstacle slot holds an obstacle."""
        return np.asarray(self.meta.get("obstacles", {}).get("active", []), dtype=bool)

    @property
    def desired_path_m(self) -> np.ndarray:
        """(P, 2) the obstacle-free desired path [m] (the waypoints if it was not recorded)."""
        return np.asarray(self.meta.get("desired_path_m", self.meta["waypoints_m"]), dtype=float)

    def tick_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Index of the latest tick at or before each time (clipped to the first tick)."""
        idx = np.searchsorted(self.t_s, np.asarray(t_s) + 1e-9, side="right") - 1
        return np.clip(idx, 0, self.n_ticks - 1)


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise RunFilesError(f"{path}: cannot read ({exc})") from exc
    if not rows:
        raise RunFilesError(f"{path}: empty file")
    return rows[0], rows[1:]


def _columns(path: Path, header: list[str], rows: list[list[str]], names: list[str]) -> np.ndarray:
    """(len(rows), len(names)) float columns; empty cells are NaN."""
    missing = [n for n in names if n not in header]
    if missing:
        raise RunFilesError(f"{path}: missing column {missing[0]!r}")
    idx = [header.index(n) for n in names]
    try:
        return np.array(
            [[float(r[i]) if r[i] != "" else np.nan for i in idx] for r in rows], dtype=float
        ).reshape(len(rows), len(idx))
    except (ValueError, IndexError) as exc:
        raise RunFilesError(f"{path}: malformed row ({exc})") from exc


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFilesError(f"{path}: cannot read ({exc})") from exc
    if not isinstance(data, dict):
        raise RunFilesError(f"{path}: not a JSON object")
    return data


def _trace(path: Path) -> dict[str, Any]:
    header, rows = _read_csv(path)
    if not rows:
        raise RunFilesError(f"{path}: no ticks")
    base = ["t", "x", "y", "theta", "vx", "vy", "omega", "x_ref", "y_ref", "theta_ref"]
    data = _columns(path, header, rows, base)
    n_obs = sum(1 for h in header if h.startswith("obs") and h.endswith("_x"))
    obs_cols = [f"obs{j + 1}_{c}" for j in range(n_obs) for c in "xy"]
    out: dict[str, Any] = {
        "t_s": data[:, 0],
        "pose": data[:, 1:4],
        "velocity": data[:, 4:7],
        "ref_pose": data[:, 7:10],
        "obstacles": _columns(path, header, rows, obs_cols).reshape(-1, n_obs, 2)
        if n_obs
        else None,
        "pose_est": _columns(path, header, rows, ["x_est", "y_est", "theta_est"])
        if "x_est" in header
        else None,
        "mode": None,
    }
    if "mode" in header:
        i = header.index("mode")
        out["mode"] = np.array([r[i] for r in rows])
    if np.any(np.diff(out["t_s"]) <= 0):
        raise RunFilesError(f"{path}: tick times are not increasing")
    return out


def _sonar(path: Path) -> SonarReadings | None:
    if not path.is_file():
        return None
    header, rows = _read_csv(path)
    data = _columns(path, header, rows, ["t", "sensor", "range_m", "x", "y", "theta"])
    return SonarReadings(data[:, 0], data[:, 1].astype(int), data[:, 2], data[:, 3:6])


def _tracks(path: Path) -> TrackRows | None:
    if not path.is_file():
        return None
    header, rows = _read_csv(path)
    data = _columns(path, header, rows, ["t", "track_id", "x", "y", "vx", "vy"])
    if "cov_xx" in header:
        cov = _columns(path, header, rows, ["cov_xx", "cov_xy", "cov_yy"])
    else:
        cov = np.full((len(rows), 3), np.nan)
    i = header.index("direction") if "direction" in header else None
    direction = np.array([r[i] if i is not None else "unknown" for r in rows], dtype=object)
    return TrackRows(data[:, 0], data[:, 1].astype(int), data[:, 2:4], data[:, 4:6], direction, cov)


def load_run(folder: Path) -> RunFiles:
    """Read a run folder written by ``mecanav run`` (or by ``mecanav reproduce``, per run).

    Raises:
        RunFilesError: if the folder is missing, lacks a required file, or a file is malformed.
    """
    folder = Path(folder)
    if not folder.exists():
        raise RunFilesError(f"{folder}: no such run folder")
    if not folder.is_dir():
        raise RunFilesError(f"{folder}: not a folder")
    missing = [n for n in REQUIRED_FILES if not (folder / n).is_file()]
    if missing:
        raise RunFilesError(
            f"{folder}: not a run folder (no {missing[0]}; write one with `mecanav run`)"
        )
    meta = _read_json(folder / "run.json")
    for key in ("robot", "waypoints_m", "control_period_s"):
        if key not in meta:
            raise RunFilesError(f"{folder / 'run.json'}: missing {key!r}")
    trace = _trace(folder / "trace.csv")
    return RunFiles(
        folder=folder,
        **trace,
        sonar=_sonar(folder / "sonar.csv"),
        tracks=_tracks(folder / "tracks.csv"),
        summary=_read_json(folder / "summary.json"),
        meta=meta,
    )
