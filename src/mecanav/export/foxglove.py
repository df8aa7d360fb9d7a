"""A Foxglove layout for an exported run: top view, speeds, sonar ranges and the mode.

The layout is a JSON file that Foxglove imports (Layouts > Import from file); its panels only
name the topics and frames of :mod:`mecanav.export.mcap`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.viz.run_files import RunFiles


def _plot(paths: list[tuple[str, str]]) -> dict[str, Any]:
    return {
        "paths": [
            {"value": v, "label": label, "enabled": True, "timestampMethod": "receiveTime"}
            for v, label in paths
        ],
        "showLegend": True,
        "xAxisVal": "timestamp",
    }


def layout(run: RunFiles) -> dict[str, Any]:
    """The layout of ``run``'s export: a top-down 3D view centred on the run and three plots."""
    pts = np.vstack([run.desired_path_m, run.pose[:, :2]])
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    extent = float(np.max(pts.max(axis=0) - pts.min(axis=0))) + 2.0
    n_sensors = len(run.meta.get("sonar", {}).get("mount_angle_rad", []))
    sonar_topics = [f"/sonar/{s + 1}" for s in range(n_sensors)]
    topics = {t: {"visible": True} for t in ("/plan", "/obstacles", "/tracks")}
    view = {
        "cameraState": {
            "distance": 1.2 * extent, "perspective": False, "phi": 0.0, "thetaOffset": 0.0,
            "target": [0.0, 0.0, 0.0], "targetOffset": [float(centre[0]), float(centre[1]), 0.0],
            "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 5000.0,
        },
        "followMode": "follow-none",
        "followTf": "map",
        "scene": {"transforms": {"showLabel": True}},
        "topics": topics,
        "transforms": {"frame:base_link": {"visible": True}},
    }  # fmt: skip
    speed = _plot([
        ("/odom.twist.twist.linear.x", "forward speed [m/s]"),
        ("/odom.twist.twist.linear.y", "sideways speed [m/s]"),
        ("/odom.twist.twist.angular.z", "yaw rate [rad/s]"),
    ])  # fmt: skip
    ranges = _plot([(f"{t}.range", f"sonar {t.rsplit('/', 1)[1]} [m]") for t in sonar_topics])
    mode = {"paths": [{"value": "/mode.data", "timestampMethod": "receiveTime"}], "isSynced": True}
    return {
        "configById": {
            "3D!mecanav": view,
            "Plot!speed": speed,
            "Plot!sonar": ranges,
            "StateTransitions!mode": mode,
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row",
            "first": "3D!mecanav",
            "second": {
                "direction": "column",
                "first": "Plot!speed",
                "second": {
                    "direction": "column",
                    "first": "Plot!sonar",
                    "second": "StateTransitions!mode",
                    "splitPercentage": 70,
                },
            },
            "splitPercentage": 60,
        },
    }
