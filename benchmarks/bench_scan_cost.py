"""What the heading scan of ``priority_active`` costs on an obstacle-free path.

A straight 8 m path at 0.28 m/s, the paper's six sonars and kalman tracking, no obstacles (so
every difference is the scan's). For ``priority_predictive`` (no scan) and ``priority_active``
with its scan on trigger "stale" (the default, without and with the rear look) and "always",
prints the time to the goal, the
RMS and largest position tracking error, the RMS heading error against the reference heading
(which includes the scan), and the largest wheel speed as a fraction of the motor's no-load
speed (the headroom the scan leaves).

A second table does the same with one disc (0.15 m, 0.38 m/s) that follows the path from
4 m behind the robot, 0.9 m to its left, so that it passes the robot from behind: the
situation of the look at a track (``look_track``, behind the cones only, on by default with
the ghosts of ended tracks), against the same method without both; it adds the least
edge-to-edge clearance and the largest heading off the path.

    python benchmarks/bench_scan_cost.py
"""

from __future__ import annotations

import numpy as np

from mecanav.metrics.run_metrics import summarize
from mecanav.model.kinematics import wheel_speeds_from_world
from mecanav.runner import simulate
from mecanav.scenario.config import scenario_from_dict

CASES = (
    ("priority_predictive", {}),
    ("priority_active", {"scan_trigger": "stale", "rear_look": False}),
    ("priority_active", {"scan_trigger": "stale"}),
    ("priority_active", {"scan_trigger": "always"}),
    ("priority_active", {"scan_trigger": "always", "scan_period_s": 2.5}),
)


BEHIND = {"radius_m": 0.15, "position_m": [-4.0, 0.9], "velocity_m_s": [0.38, 0.0]}
"""A disc that passes the robot from behind on its left."""
LOOK_CASES = (
    ("priority_active", {"look_track": False, "ghost_hold_s": 0.0}),
    ("priority_active", {}),
)  # fmt: skip
"""Without the look at a track and the ghosts of ended tracks, and with them (the defaults)."""


def run(method: str, options: dict, obstacles: list | None = None) -> dict[str, float]:
    """One run (obstacle-free unless ``obstacles`` are given); the cost figures."""
    sc = scenario_from_dict(
        {
            "name": "scan_cost",
            "path": {"shape": "polyline", "points_m": [[0, 0], [8, 0]], "speed_m_s": 0.28},
            "avoidance": {"method": method, **options},
            "perception": {"method": "kalman"},
            "obstacles": obstacles or [],
        }
    )
    rec = simulate(sc)
    s = summarize(rec)
    st = rec.channels["state"][:, 0]
    wheels = wheel_speeds_from_world(st[:, 3:6], st[:, 2], sc.robot)
    clear = s.get("min_clearance_m")
    return {
        "clear_m": np.nan if clear is None else float(clear),
        "turn_deg": float(np.degrees(np.abs(np.angle(np.exp(1j * st[:, 2]))).max())),
        "time_s": s["duration_s"],
        "err_rms_m": s["tracking_error_rms_m"],
        "err_max_m": s["tracking_error_max_m"],
        "heading_rms_deg": float(np.degrees(s["heading_error_rms_rad"])),
        "wheel_peak_frac": float(np.abs(wheels).max() / sc.robot.max_wheel_speed_rad_s),
    }


def main() -> None:
    """Print one row per case."""
    print("| method | options | time to goal [s] | RMS / max position error [m] | "
          "RMS heading error [deg] | peak wheel speed / no-load |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for method, options in CASES:
        r = run(method, options)
        print(
            f"| {method} | {options or '—'} | {r['time_s']:.2f} | "
            f"{r['err_rms_m']:.4f} / {r['err_max_m']:.4f} | {r['heading_rms_deg']:.2f} | "
            f"{r['wheel_peak_frac']:.2f} |"
        )
    print()
    print("| with a disc passing from behind | time to goal [s] | least clearance [m] | "
          "largest heading off the path [deg] | RMS / max position error [m] | "
          "peak wheel speed / no-load |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for method, options in LOOK_CASES:
        r = run(method, options, [BEHIND])
        print(
            f"| {options or 'defaults'} | {r['time_s']:.2f} | {r['clear_m']:.3f} | "
            f"{r['turn_deg']:.1f} | {r['err_rms_m']:.4f} / {r['err_max_m']:.4f} | "
            f"{r['wheel_peak_frac']:.2f} |"
        )


if __name__ == "__main__":
    main()
