"""The files of ``mecanav plan``: plan.json's summary of an ABC plan and path.csv."""

from __future__ import annotations

from pathlib import Path
from typing import Any

PLAN_ROWS = (
    ("length_m", "path length", "m"),
    ("yardstick_length_m", "shortest (visibility graph)", "m"),
    ("length_ratio", "length / shortest", ""),
    ("smoothness_rad", "smoothness Σ|Δheading|", "rad"),
    ("min_clearance_m", "min clearance", "m"),
    ("evaluations", "cost evaluations", ""),
    ("wall_time_s", "wall time", "s"),
)


def plan_summary(result: Any, config: Any, wall_time_s: float) -> dict[str, Any]:
    """plan.json of a plan (non-finite numbers become null)."""
    import dataclasses
    import math

    def num(value: float) -> float | None:
        return float(value) if math.isfinite(value) else None

    yardstick = result.yardstick_length_m
    ratio = result.length_m / yardstick if math.isfinite(yardstick) and yardstick > 0 else None
    return {
        "length_m": num(result.length_m),
        "smoothness_rad": num(result.smoothness_rad),
        "min_clearance_m": num(result.min_clearance_m),
        "cost": num(result.cost),
        "evaluations": int(result.evaluations),
        "yardstick_length_m": num(yardstick),
        "length_ratio": ratio,
        "feasible": bool(result.feasible),
        "waypoints_m": [[float(x), float(y)] for x, y in result.waypoints],
        "planner": dataclasses.asdict(config),
        "wall_time_s": wall_time_s,
    }


def write_path_csv(path: Path, points: Any) -> Path:
    """The dense planned path as ``x,y`` rows [m]."""
    lines = ["x,y"] + [f"{float(x):.6f},{float(y):.6f}" for x, y in points]
    path.write_text("\n".join(lines) + "\n")
    return path
