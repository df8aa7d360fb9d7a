"""Export a recorded run as a ROS 2 bag in MCAP, readable by Foxglove and ROS 2 bag tools.

Frames follow REP 103 (x forward, y left, z up; angles counter-clockwise) and REP 105: ``map``
(the world the simulation runs in) -> ``odom`` (where odometry starts; identity to ``map``
unless the run dead-reckoned its pose) -> ``base_link`` (the body centre) -> ``sonar_1`` ...
``sonar_6`` (each sensor's mount point, x along its axis). Topics:

==============  ===============================  =========================================
topic           type                             one message per
==============  ===============================  =========================================
/tf             tf2_msgs/msg/TFMessage           tick: map->odom, odom->base_link, sonars
/odom           nav_msgs/msg/Odometry            tick (twist in base_link)
/sonar/1 ... 6  sensor_msgs/msg/Range            reading (ULTRASOUND; +Inf = no echo)
/plan           nav_msgs/msg/Path                second of simulated time (desired path)
/obstacles      visualization_msgs/MarkerArray   tick (true obstacles, cylinders)
/tracks         visualization_msgs/MarkerArray   tick (estimate: 2σ ellipse or dot; velocity)
/mode           std_msgs/msg/String              tick (planner mode)
==============  ===============================  =========================================

Timestamps (log, publish and header) are the simulation clock from t = 0, in nanoseconds.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mecanav.export.ros_msgs import schema_name, schema_text
from mecanav.viz.run_files import RunFiles

PLAN_PERIOD_S = 1.0
"""/plan is published at the first tick and then once per this much simulated time [s]."""
OBSTACLE_HEIGHT_M = 0.3
"""Height of the obstacle cylinders (the simulation is planar) [m]."""
TRACK_MARKER_M = 0.08
"""Diameter of the dot marking a track without covariance, and least ellipse axis [m]."""
ELLIPSE_SIGMA = 2.0
"""Track covariance ellipses are drawn at this many standard deviations."""
ARROW_HORIZON_S = 1.0
"""A track's velocity arrow is the distance it covers in this time [s]."""
ULTRASOUND = 0
ARROW, CYLINDER, DELETEALL = 0, 3, 3
TOPIC_TYPES = {
    "/tf": "tf2_msgs/TFMessage",
    "/odom": "nav_msgs/Odometry",
    "/plan": "nav_msgs/Path",
    "/obstacles": "visualization_msgs/MarkerArray",
    "/tracks": "visualization_msgs/MarkerArray",
    "/mode": "std_msgs/String",
}
"""Message type of each topic (short names), besides the /sonar/N topics (sensor_msgs/Range)."""


class ExportError(ValueError):
    """The export cannot be made (a missing optional dependency)."""


@dataclass(frozen=True)
class ExportResult:
    """What :func:`write_mcap` wrote.

    Attributes:
        path: The MCAP file.
        counts: Messages per topic.
        span_s: Simulated time covered [s].
    """

    path: Path
    counts: dict[str, int]
    span_s: float

    @property
    def n_messages(self) -> int:
        """Messages in the file."""
        return sum(self.counts.values())


def _ns(t_s: float) -> int:
    return round(t_s * 1e9)


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str) -> dict[str, Any]:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _quat(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def _pose(x: float, y: float, yaw: float, z: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": _quat(yaw)}


def _tf(ns: int, parent: str, child: str, x: float, y: float, yaw: float) -> dict[str, Any]:
    return {
        "header": _header(ns, parent),
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": _quat(yaw)},
    }


def map_to_odom(true_pose: np.ndarray, odom_pose: np.ndarray) -> tuple[float, float, float]:
    """The map->odom transform (x, y, yaw) that puts ``odom_pose`` (in odom) at ``true_pose``."""
    phi = float(true_pose[2] - odom_pose[2])
    c, s = math.cos(phi), math.sin(phi)
    x = float(true_pose[0] - (c * odom_pose[0] - s * odom_pose[1]))
    y = float(true_pose[1] - (s * odom_pose[0] + c * odom_pose[1]))
    return x, y, math.atan2(s, c)


def _colour(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


_ZERO_STAMP = {"sec": 0, "nanosec": 0}
_MARKER_REST = {
    "lifetime": _ZERO_STAMP, "frame_locked": False, "points": [], "colors": [],
    "texture_resource": "", "texture": {"header": {"stamp": _ZERO_STAMP, "frame_id": ""},
                                        "format": "", "data": b""},
    "uv_coordinates": [], "text": "", "mesh_resource": "",
    "mesh_file": {"filename": "", "data": b""}, "mesh_use_embedded_materials": False,
}  # fmt: skip
"""The Marker fields the export leaves empty (given in full: the encoder is faster so)."""


def _marker(
    ns: int, name: str, ident: int, kind: int, action: int = 0, **fields: Any
) -> dict[str, Any]:
    base = {"header": _header(ns, "map"), "ns": name, "id": ident, "type": kind,
            "action": action, "pose": _pose(0.0, 0.0, 0.0), "scale": {"x": 1.0, "y": 1.0, "z": 1.0},
            "color": _colour(1.0, 1.0, 1.0, 1.0)}  # fmt: skip
    return base | _MARKER_REST | fields


class _Topics:
    """Builds each topic's messages from a run (pure: no file access)."""

    def __init__(self, run: RunFiles) -> None:
        self.run = run
        self.sonar_meta = run.meta.get("sonar")
        self.n_sensors = len(self.sonar_meta["mount_angle_rad"]) if self.sonar_meta else 0
        self.odom_pose = run.pose_est if run.pose_est is not None else run.pose
        path = run.desired_path_m
        d = np.diff(path, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
        self.path_yaw = np.append(yaw, yaw[-1] if len(yaw) else 0.0)

    def sonar_frames(self, ns: int) -> list[dict[str, Any]]:
        m = self.sonar_meta
        if not m:
            return []
        out = []
        for s in range(self.n_sensors):
            mount, r0 = m["mount_angle_rad"][s], m["mount_radius_m"]
            out.append(_tf(ns, "base_link", f"sonar_{s + 1}", r0 * math.cos(mount),
                           r0 * math.sin(mount), m["pointing_angle_rad"][s]))  # fmt: skip
        return out

    def tf(self, k: int, ns: int) -> dict[str, Any]:
        true, odom = self.run.pose[k], self.odom_pose[k]
        mx, my, myaw = map_to_odom(true, odom)
        transforms = [
            _tf(ns, "map", "odom", mx, my, myaw),
            _tf(ns, "odom", "base_link", float(odom[0]), float(odom[1]), float(odom[2])),
            *self.sonar_frames(ns),
        ]
        return {"transforms": transforms}

    def odom(self, k: int, ns: int) -> dict[str, Any]:
        x, y, th = (float(v) for v in self.odom_pose[k])
        vx, vy, om = (float(v) for v in self.run.velocity[k])
        c, s = math.cos(self.run.pose[k, 2]), math.sin(self.run.pose[k, 2])
        twist = {
            "linear": {"x": c * vx + s * vy, "y": -s * vx + c * vy, "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": om},
        }
        return {
            "header": _header(ns, "odom"),
            "child_frame_id": "base_link",
            "pose": {"pose": _pose(x, y, th), "covariance": [0.0] * 36},
            "twist": {"twist": twist, "covariance": [0.0] * 36},
        }

    def plan(self, ns: int) -> dict[str, Any]:
        path = self.run.desired_path_m
        poses = [
            {"header": _header(ns, "map"), "pose": _pose(float(p[0]), float(p[1]), float(yaw))}
            for p, yaw in zip(path, self.path_yaw, strict=True)
        ]
        return {"header": _header(ns, "map"), "poses": poses}

    def obstacles(self, k: int, ns: int) -> dict[str, Any]:
        obs, markers = self.run.obstacles, []
        if obs is not None:
            radius, active = self.run.obstacle_radius_m, self.run.obstacle_active
            grey = _colour(0.5, 0.5, 0.5, 0.8)
            for j in np.flatnonzero(active[: obs.shape[1]]):
                d = 2.0 * float(radius[j])
                x, y = float(obs[k, j, 0]), float(obs[k, j, 1])
                pose = _pose(x, y, 0.0, OBSTACLE_HEIGHT_M / 2)
                scale = {"x": d, "y": d, "z": OBSTACLE_HEIGHT_M}
                markers.append(
                    _marker(
                        ns, "obstacles", int(j) + 1, CYLINDER, pose=pose, scale=scale, color=grey
                    )
                )
        return {"markers": markers}

    def tracks(self, rows: slice, ns: int) -> dict[str, Any]:
        markers = [_marker(ns, "", 0, ARROW, action=DELETEALL)]
        tr = self.run.tracks
        if tr is None:
            return {"markers": markers}
        purple, faint = _colour(0.58, 0.40, 0.74, 1.0), _colour(0.58, 0.40, 0.74, 0.4)
        for i in range(rows.start, rows.stop):
            ident = int(tr.track_id[i])
            x, y = (float(v) for v in tr.position_m[i])
            ellipse = _ellipse(tr.cov_m2[i])
            if ellipse is not None:  # the estimate and its ELLIPSE_SIGMA ellipse
                a, b, yaw = ellipse
                size = {"x": max(a, TRACK_MARKER_M), "y": max(b, TRACK_MARKER_M), "z": 0.01}
                markers.append(
                    _marker(ns, "tracks", ident, CYLINDER, pose=_pose(x, y, yaw, 0.005),
                            scale=size, color=faint)
                )  # fmt: skip
            else:  # an estimate without covariance: a dot
                dot = {"x": TRACK_MARKER_M, "y": TRACK_MARKER_M, "z": 0.02}
                markers.append(
                    _marker(ns, "tracks", ident, CYLINDER, pose=_pose(x, y, 0.0, 0.01),
                            scale=dot, color=purple)
                )  # fmt: skip
            vx, vy = (float(v) * ARROW_HORIZON_S for v in tr.velocity_m_s[i])
            if math.hypot(vx, vy) > 1e-3:
                pts = [{"x": x, "y": y, "z": 0.02}, {"x": x + vx, "y": y + vy, "z": 0.02}]
                shape = {"x": 0.02, "y": 0.05, "z": 0.05}  # shaft and head diameter, head length
                markers.append(
                    _marker(ns, "track_velocity", ident, ARROW, points=pts, scale=shape,
                            color=purple)
                )  # fmt: skip
        return {"markers": markers}

    def sonar(self, i: int, ns: int) -> tuple[str, dict[str, Any]]:
        m, sonar = self.sonar_meta, self.run.sonar
        s = int(sonar.sensor[i])
        rng = float(sonar.range_m[i])
        msg = {
            "header": _header(ns, f"sonar_{s}"),
            "radiation_type": ULTRASOUND,
            "field_of_view": float(m["fov_rad"]),
            "min_range": float(m["range_min_m"]),
            "max_range": float(m["range_max_m"]),
            "range": rng if math.isfinite(rng) else math.inf,
        }
        return f"/sonar/{s}", msg


def _ellipse(cov: np.ndarray) -> tuple[float, float, float] | None:
    """Full axes lengths and yaw of the ELLIPSE_SIGMA ellipse of (xx, xy, yy), None if unknown."""
    if not np.all(np.isfinite(cov)):
        return None
    lam, vec = np.linalg.eigh(np.array([[cov[0], cov[1]], [cov[1], cov[2]]]))
    lam = np.clip(lam, 0.0, None)
    major = vec[:, 1]
    return (
        float(2 * ELLIPSE_SIGMA * math.sqrt(lam[1])),
        float(2 * ELLIPSE_SIGMA * math.sqrt(lam[0])),
        float(math.atan2(major[1], major[0])),
    )


def _spans(row_t: np.ndarray, tick_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each tick, the [start, stop) rows whose time is that tick's."""
    return (
        np.searchsorted(row_t, tick_t - 1e-6, side="left"),
        np.searchsorted(row_t, tick_t + 1e-6, side="right"),
    )


def messages(run: RunFiles) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Every message of the export, in time order: (topic, time [ns], message)."""
    topics = _Topics(run)
    t = run.t_s
    sonar_spans = _spans(run.sonar.t_s, t) if run.sonar is not None else None
    track_spans = _spans(run.tracks.t_s, t) if run.tracks is not None else None
    next_plan = float(t[0])
    for k in range(run.n_ticks):
        ns = _ns(float(t[k]))
        yield "/tf", ns, topics.tf(k, ns)
        yield "/odom", ns, topics.odom(k, ns)
        if t[k] >= next_plan - 1e-9:
            yield "/plan", ns, topics.plan(ns)
            next_plan += PLAN_PERIOD_S
        if run.obstacles is not None:
            yield "/obstacles", ns, topics.obstacles(k, ns)
        if track_spans is not None:
            rows = slice(int(track_spans[0][k]), int(track_spans[1][k]))
            yield "/tracks", ns, topics.tracks(rows, ns)
        if run.mode is not None:
            yield "/mode", ns, {"data": str(run.mode[k])}
        if sonar_spans is not None and topics.sonar_meta:
            for i in range(int(sonar_spans[0][k]), int(sonar_spans[1][k])):
                reading_ns = _ns(float(run.sonar.t_s[i]))
                topic, msg = topics.sonar(i, reading_ns)
                yield topic, reading_ns, msg


def writer_class():
    try:
        from mcap_ros2.writer import Writer
    except ImportError as exc:
        raise ExportError(
            "MCAP export needs mcap and mcap-ros2-support: pip install 'mecanav[mcap]'"
        ) from exc
    return Writer


def write_mcap(run: RunFiles, path: Path) -> ExportResult:
    """Write every topic of ``run`` into the MCAP file ``path`` (overwritten).

    Raises:
        ExportError: without the mcap / mcap-ros2-support libraries.
        OSError: when ``path`` cannot be written.
    """
    writer_cls = writer_class()
    counts: dict[str, int] = {}
    with path.open("wb") as fh:
        writer = writer_cls(fh)
        schemas: dict[str, Any] = {}
        for topic, ns, msg in messages(run):
            short = TOPIC_TYPES.get(topic, "sensor_msgs/Range")
            if short not in schemas:
                schemas[short] = writer.register_msgdef(schema_name(short), schema_text(short))
            seq = counts.get(topic, 0)
            writer.write_message(topic, schemas[short], msg, log_time=ns, publish_time=ns,
                                 sequence=seq)  # fmt: skip
            counts[topic] = seq + 1
        writer.add_metadata("mecanav", {"run": run.name, "frames": "map -> odom -> base_link"})
        writer.finish()
    span = float(run.t_s[-1] - run.t_s[0])
    return ExportResult(path, counts, span)
