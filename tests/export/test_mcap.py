"""The MCAP export read back with the mcap reader and the ROS 2 decoder."""

from __future__ import annotations

import csv
import json
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from mecanav.export import ExportError, export_run, layout_path
from mecanav.export import mcap as mcap_export
from recorded_run import write_run

TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/odom": "nav_msgs/msg/Odometry",
    "/plan": "nav_msgs/msg/Path",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/tracks": "visualization_msgs/msg/MarkerArray",
    "/mode": "std_msgs/msg/String",
    **{f"/sonar/{s}": "sensor_msgs/msg/Range" for s in range(1, 7)},
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run that dead-reckons its pose with noisy encoders, so that map -> odom is not identity."""
    folder = tmp_path_factory.mktemp("run") / "recorded"
    return write_run(folder, pose_source="odometry", encoder_noise_std_rad_s=0.2)


@pytest.fixture(scope="module")
def bag(run_dir: Path) -> dict[str, Any]:
    """Every message of the export, in file order, decoded."""
    done = export_run(run_dir, "foxglove")
    out: dict[str, Any] = {"result": done, "by_topic": defaultdict(list), "order": []}
    with done.mcap.path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        out["profile"] = reader.get_header().profile
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            item = (message.log_time, message.publish_time, schema, channel, decoded)
            out["by_topic"][channel.topic].append(item)
            out["order"].append(message.log_time)
    return out


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _ns(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> np.ndarray:
    """Pose b (in a's frame) in a's parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def _yaw(q: Any) -> float:
    assert q.x == 0.0 and q.y == 0.0
    return 2.0 * math.atan2(q.z, q.w)


def _xyyaw(tf: Any) -> tuple[float, float, float]:
    tr = tf.transform
    return tr.translation.x, tr.translation.y, _yaw(tr.rotation)


def test_every_topic_with_its_schema(bag: dict[str, Any]) -> None:
    assert bag["profile"] == "ros2"
    assert set(bag["by_topic"]) == set(TYPES)
    for topic, items in bag["by_topic"].items():
        _, _, schema, channel, _ = items[0]
        assert schema.name == TYPES[topic] and schema.encoding == "ros2msg"
        assert channel.message_encoding == "cdr"


def test_counts_are_the_recorded_ticks_and_readings(bag: dict[str, Any], run_dir: Path) -> None:
    ticks = len(_csv(run_dir / "trace.csv"))
    readings = _csv(run_dir / "sonar.csv")
    for topic in ("/tf", "/odom", "/obstacles", "/tracks", "/mode"):
        assert len(bag["by_topic"][topic]) == ticks, topic
    for s in range(1, 7):
        assert len(bag["by_topic"][f"/sonar/{s}"]) == sum(int(r["sensor"]) == s for r in readings)
    assert bag["result"].mcap.n_messages == len(bag["order"])


def test_timestamps_are_the_simulation_clock_and_monotonic(
    bag: dict[str, Any], run_dir: Path
) -> None:
    assert bag["order"] == sorted(bag["order"])  # written in time order
    trace_t = [float(r["t"]) for r in _csv(run_dir / "trace.csv")]
    odom = bag["by_topic"]["/odom"]
    assert [lt for lt, *_ in odom] == [round(t * 1e9) for t in trace_t]
    for items in bag["by_topic"].values():
        for log_time, publish_time, *_, msg in items:
            assert publish_time == log_time
            header = getattr(msg, "header", None)
            if header is not None:
                assert _ns(header.stamp) == log_time
    plans = [lt for lt, *_ in bag["by_topic"]["/plan"]]
    assert plans[0] == 0 and np.all(np.abs(np.diff(plans) - 1e9) <= 0.02e9 + 1)


def test_a_range_equals_its_csv_reading(bag: dict[str, Any], run_dir: Path) -> None:
    meta = json.loads((run_dir / "run.json").read_text())["sonar"]
    readings = _csv(run_dir / "sonar.csv")
    seen = {"echo": 0, "none": 0}
    for s in range(1, 7):
        rows = [r for r in readings if int(r["sensor"]) == s]
        for r, (log_time, *_, msg) in zip(rows, bag["by_topic"][f"/sonar/{s}"], strict=True):
            assert log_time == round(float(r["t"]) * 1e9)
            assert msg.header.frame_id == f"sonar_{s}" and msg.radiation_type == 0
            assert msg.field_of_view == pytest.approx(meta["fov_rad"], rel=1e-6)
            assert msg.min_range == pytest.approx(meta["range_min_m"], rel=1e-6)
            assert msg.max_range == pytest.approx(meta["range_max_m"], rel=1e-6)
            if r["range_m"] == "":
                assert msg.range == math.inf  # REP 117: no echo within range
                seen["none"] += 1
            else:
                assert msg.range == pytest.approx(float(r["range_m"]), rel=1e-6)
                seen["echo"] += 1
    assert seen["echo"] > 0 and seen["none"] > 0


def test_tf_tree_is_consistent_with_the_trace(bag: dict[str, Any], run_dir: Path) -> None:
    trace = _csv(run_dir / "trace.csv")
    meta = json.loads((run_dir / "run.json").read_text())["sonar"]
    drift = 0.0
    for row, (*_, msg) in zip(trace, bag["by_topic"]["/tf"], strict=True):
        tfs = {(t.header.frame_id, t.child_frame_id): t for t in msg.transforms}
        expected = {("map", "odom"), ("odom", "base_link")}
        expected |= {("base_link", f"sonar_{s}") for s in range(1, 7)}
        assert set(tfs) == expected
        odom_base = _xyyaw(tfs[("odom", "base_link")])
        est = [float(row[c]) for c in ("x_est", "y_est", "theta_est")]
        np.testing.assert_allclose(odom_base, est, atol=1e-9)
        pose = _compose(_xyyaw(tfs[("map", "odom")]), odom_base)  # map -> base_link
        true = np.array([float(row[c]) for c in ("x", "y", "theta")])
        np.testing.assert_allclose(pose[:2], true[:2], atol=1e-9)
        assert math.remainder(pose[2] - true[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        drift = max(drift, math.hypot(true[0] - est[0], true[1] - est[1]))
        for s in range(6):
            x, y, yaw = _xyyaw(tfs[("base_link", f"sonar_{s + 1}")])
            m, r0 = meta["mount_angle_rad"][s], meta["mount_radius_m"]
            np.testing.assert_allclose([x, y], [r0 * math.cos(m), r0 * math.sin(m)], atol=1e-12)
            assert yaw == pytest.approx(meta["pointing_angle_rad"][s], abs=1e-12)
    assert drift > 1e-4  # the odometry drifted, so map -> odom carried the correction


def test_odom_mode_and_markers_follow_the_files(bag: dict[str, Any], run_dir: Path) -> None:
    trace = _csv(run_dir / "trace.csv")
    tracks = _csv(run_dir / "tracks.csv")
    by_t: dict[str, int] = defaultdict(int)
    for r in tracks:
        by_t[r["t"]] += 1
    for k in range(0, len(trace), 7):
        row = trace[k]
        *_, odom = bag["by_topic"]["/odom"][k]
        assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
        twist = odom.twist.twist.linear
        assert math.hypot(twist.x, twist.y) == pytest.approx(
            math.hypot(float(row["vx"]), float(row["vy"])), abs=1e-9
        )
        assert bag["by_topic"]["/mode"][k][-1].data == row["mode"]
        (obstacle,) = bag["by_topic"]["/obstacles"][k][-1].markers
        assert obstacle.header.frame_id == "map"
        assert obstacle.pose.position.x == float(row["obs1_x"])
        assert obstacle.pose.position.y == float(row["obs1_y"])
        assert obstacle.scale.x == pytest.approx(0.3)
        markers = bag["by_topic"]["/tracks"][k][-1].markers
        assert markers[0].action == 3  # DELETEALL, then this tick's tracks
        t_key = next((t for t in by_t if abs(float(t) - float(row["t"])) < 1e-6), None)
        assert sum(m.ns == "tracks" for m in markers) == (by_t[t_key] if t_key else 0)


def test_foxglove_layout_names_exported_topics(bag: dict[str, Any]) -> None:
    layout_file = bag["result"].layout
    assert layout_file == layout_path(bag["result"].mcap.path)
    layout = json.loads(layout_file.read_text())
    panels = layout["configById"]
    assert set(panels) == {"3D!mecanav", "Plot!speed", "Plot!sonar", "StateTransitions!mode"}
    assert set(panels["3D!mecanav"]["topics"]) <= set(TYPES)
    paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
    assert paths and {p.split(".")[0] for p in paths} <= set(TYPES)


def test_bad_exports_write_nothing(run_dir: Path, tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(ExportError, match="did you mean 'mcap'"):
        export_run(run_dir, "mcpa", tmp_path / "a.mcap")
    with pytest.raises(ValueError, match="is a folder"):
        export_run(run_dir, "mcap", tmp_path)

    def fail(run, path):
        path.write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr("mecanav.export.write_mcap", fail)
    with pytest.raises(OSError, match="disk full"):
        export_run(run_dir, "foxglove", tmp_path / "b.mcap")
    assert list(tmp_path.iterdir()) == []


def test_missing_libraries_are_a_clear_error(run_dir: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "mcap_ros2.writer", None)
    with pytest.raises(ExportError, match=r"mcap-ros2-support.*mecanav\[mcap\]"):
        export_run(run_dir, "mcap", tmp_path / "x" / "a.mcap")
    assert not (tmp_path / "x").exists()
    assert mcap_export.TOPIC_TYPES["/tf"] == "tf2_msgs/TFMessage"
