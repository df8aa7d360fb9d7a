"""One wheel dead from mid-path on the question-mark paths: reached, RMS tracking error.

Run: ``python benchmarks/bench_wheel_fault.py [--paths question_mark_1 question_mark_2]``

For each path and each wheel (1-4, FL FR RL RR) the wheel's motor dies at half the reference
duration and stays dead. Each case runs twice in one batch-free loop, side by side: with the
controller's fault detection and torque reallocation (the default) and without it. Printed per
case: goal reached, RMS and largest tracking error against the timed reference [m], the time
the controller marked the wheel [s after the fault]; then two wheels dead (the base is
under-actuated: any two Mecanum wheels span only two of the plane's three degrees of freedom)
and a slipping wheel (a quarter of its torque). The target is RMS <= 0.05 m with one wheel
dead. Sonar and obstacles are off: this measures the tracking loop alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from mecanav.planning.paths import NAMED_PATHS
from mecanav.runner import full_summary, simulate
from mecanav.scenario.config import scenario_from_dict

TARGET_RMS_M = 0.05


def scenario(path: str, faults: list[dict], reallocate: bool) -> object:
    sc = scenario_from_dict(
        {
            "name": f"{path}_fault",
            "path": {"shape": path},
            "sonar": {"enabled": False},
            "controller": {"reallocation": {"enabled": reallocate}},
            "faults": faults,
        }
    )
    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, record=True))


def measure(path: str, faults: list[dict], reallocate: bool) -> dict:
    t0 = time.perf_counter()
    rec = simulate(scenario(path, faults, reallocate))
    s = full_summary(rec, None)
    detected = {d["wheel"]: d["t_s"] for d in s.get("wheel_faults_detected", [])}
    return {
        "reached": s["reached_goal"],
        "rms": s["tracking_error_rms_m"],
        "max": s["tracking_error_max_m"],
        "detected": detected,
        "rank": s.get("actuation_rank", 3),
        "wall": time.perf_counter() - t0,
    }


def fmt(row: dict, onset: float, wheels: list[int]) -> str:
    marks = ", ".join(
        f"w{w} +{row['detected'][w] - onset:.2f} s" if w in row["detected"] else f"w{w} -"
        for w in wheels
    )
    return (
        f"reached {'yes' if row['reached'] else 'NO ':3s}  RMS {row['rms']:.4f} m  "
        f"max {row['max']:.4f} m  marked: {marks}  rank {row['rank']}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", nargs="+", default=["question_mark_1"], choices=sorted(NAMED_PATHS))
    args = ap.parse_args()
    worst = 0.0
    for path in args.paths:
        onset = round(NAMED_PATHS[path].duration_s / 2, 2)
        print(f"{path}: wheel fault at t = {onset:.2f} s (mid-path)")
        cases = [(f"wheel {w} dead", [w], "wheel_dead", None) for w in (1, 2, 3, 4)]
        cases += [("wheels 1+4 dead", [1, 4], "wheel_dead", None)]
        cases += [("wheel 2 slips (25%)", [2], "wheel_slip", 0.25)]
        for label, wheels, kind, value in cases:
            faults = [
                {"kind": kind, "wheel": w, "start_s": onset}
                | ({} if value is None else {"value": value})
                for w in wheels
            ]
            on, off = measure(path, faults, True), measure(path, faults, False)
            print(f"  {label:20s} reallocation on : {fmt(on, onset, wheels)}")
            print(f"  {'':20s} reallocation off: {fmt(off, onset, wheels)}")
            if len(wheels) == 1 and kind == "wheel_dead":
                worst = max(worst, on["rms"] if on["reached"] else float("inf"))
    verdict = "met" if worst <= TARGET_RMS_M else "NOT met"
    print(
        f"one wheel dead, worst RMS with reallocation: {worst:.4f} m (target <= 0.05 m: {verdict})"
    )


if __name__ == "__main__":
    main()
