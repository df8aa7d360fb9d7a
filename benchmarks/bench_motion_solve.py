"""Cost of one slot's moving-circle solve (the compiled ``solve_slot``), µs per solve.

The ring buffers are those the kalman tracker holds after ``bench_extent_cost.py``'s scene
(20 worlds of five static discs, 300 ticks); the 50 first slots with at least 8 echoes are
solved again and again, from (0.3, ..., 0.3), at the last tick's time plus 10 ms, in one
compiled loop (its own dispatch not counted per solve). Five timings of 200 rounds, process
CPU time; it runs on trees whose ``solve_slot`` takes scratch arrays or not.

Run: ``python benchmarks/bench_motion_solve.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_extent_cost  # the same scene
import mecanav.perception.kalman.compiled.motion as cm
from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.base import with_kernels
from mecanav.sensing.base import make_sensor
from mecanav.sensing.sonar import SonarConfig

SCRATCH = hasattr(cm, "motion_scratch")


@njit
def _loop(rec, idx, t_s, pm, reps):
    """The solves of the slots idx (M, 2) of rec, reps times; a sum of the results."""
    start, prior = np.zeros(5), np.zeros(5)
    par, out = np.empty(5), np.empty(4)
    acc = 0.0
    if SCRATCH:
        scratch = cm.motion_scratch(rec.shape[2])
    for _ in range(reps):
        for q in range(idx.shape[0]):
            w, t = idx[q, 0], idx[q, 1]
            for i in range(5):
                start[i], prior[i] = 0.3, 0.3
            if SCRATCH:
                cm.solve_slot(rec[w, t], t_s, start, prior, 1.0, 0.0, pm, par, out, scratch)
            else:
                cm.solve_slot(rec[w, t], t_s, start, prior, 1.0, 0.0, pm, par, out)
            acc += par[0] + out[0]
    return acc


def main() -> None:
    """Print the median µs per solve of five timings."""
    sensor = make_sensor("sonar", SonarConfig())
    ticks = bench_extent_cost.inputs(20)
    config = PerceptionConfig(method="kalman", options={"extent": "estimated"})
    tracker = with_kernels(make_tracker(config, sensor), True)
    state = tracker.init(20)
    for inp in ticks:
        state = tracker.update(state, inp)
    rec = np.array(state.extent.motion.records)
    full = np.isfinite(rec[..., 0]).sum(axis=-1) >= 8
    idx = np.argwhere(full)[:50]
    pm = cm.motion_params(tracker.options, config.min_speed_m_s)
    t_s = float(ticks[-1].t_s) + 0.01
    check = _loop(rec, idx, t_s, pm, 1)
    times = []
    for _ in range(5):
        c0 = time.process_time()
        _loop(rec, idx, t_s, pm, 200)
        times.append((time.process_time() - c0) / (200 * len(idx)) * 1e6)
    print(f"{len(idx)} slots (check sum {check:.12g}): {np.median(times):.2f} µs per solve "
          f"(median of {', '.join(f'{x:.2f}' for x in times)})")  # fmt: skip


if __name__ == "__main__":
    main()
