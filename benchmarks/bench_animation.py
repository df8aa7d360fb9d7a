"""Cost of drawing and exporting a recorded run: the GIF, the MP4 and the MCAP bag.

Simulates the paper's Example 1 once (or reads ``--run DIR``), then, interleaved over
``--repeats`` rounds, renders the GIF and the MP4 at 10 fps and writes the MCAP export, and
prints for each the median wall time, the median CPU time of this process (``process_time``;
the MP4's ffmpeg encoder runs in its own process and is not in it), frames or messages and the
file size. What is timed is what ``mecanav animate`` and ``mecanav export`` do after reading
the run: loading the files, building the scene, drawing every frame, encoding and writing.

Run: ``python benchmarks/bench_animation.py [--run DIR] [--repeats 3] [--fps 10]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from mecanav.export import export_run
from mecanav.reproduce import packaged_scenario
from mecanav.runner import run_scenario
from mecanav.scenario.config import load_scenario
from mecanav.viz.animate import animate


def _timed(fn: Callable[[], object]) -> tuple[float, float, object]:
    """(wall s, CPU s of this process, result) of one call."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="a run folder [default: simulate Example 1]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--fps", type=float, default=10.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-anim-") as tmp:
        run_dir = args.run
        if run_dir is None:
            run_dir = Path(tmp) / "example1"
            t0 = time.perf_counter()
            scenario = load_scenario(packaged_scenario("paper_example1.toml"))
            run_scenario(scenario, run_dir, twin=False)
            print(f"simulated paper Example 1 into a temporary folder in "
                  f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        jobs: dict[str, Callable[[], object]] = {
            "GIF": lambda: animate(run_dir, Path(tmp) / "a.gif", fps=args.fps),
            "MP4": lambda: animate(run_dir, Path(tmp) / "a.mp4", fps=args.fps),
            "MCAP": lambda: export_run(run_dir, "mcap", Path(tmp) / "a.mcap"),
        }
        samples: dict[str, list[tuple[float, float]]] = {k: [] for k in jobs}
        results: dict[str, object] = {}
        for _ in range(args.repeats):  # interleaved: each round runs every job once
            for name, job in jobs.items():
                wall, cpu, results[name] = _timed(job)
                samples[name].append((wall, cpu))
        print(f"medians of {args.repeats} interleaved rounds "
              "(wall clock on a machine other jobs may load; CPU of this process):")  # fmt: skip
        for name, rows in samples.items():
            wall = statistics.median(w for w, _ in rows)
            cpu = statistics.median(c for _, c in rows)
            res = results[name]
            if name == "MCAP":
                what = f"{res.mcap.n_messages} messages, {res.mcap.span_s:.1f} s simulated"
                size = res.mcap.path.stat().st_size
            else:
                what = (f"{res.n_frames} frames {res.size_px[0]}×{res.size_px[1]}, "
                        f"{res.sim_span_s:.1f} s simulated at {res.fps:g} fps, "
                        f"{1e3 * res.render_s / res.n_frames:.1f} ms/frame drawing (last round)")  # fmt: skip
                size = res.path.stat().st_size
            print(
                f"  {name:5s} wall {wall:6.2f} s   CPU {cpu:6.2f} s   {size / 1e6:5.2f} MB   {what}"
            )


if __name__ == "__main__":
    main()
