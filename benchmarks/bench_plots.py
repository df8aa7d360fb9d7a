"""The CPU time of the standard plots of one run, in one warm process: what a plot worker does.

Run: ``python benchmarks/bench_plots.py [--rounds 7] [--scenario FILE.toml]``

The scenario is simulated once; then, after :func:`mecanav.viz.plot_workers.prepare` (what a
plot worker does first: matplotlib's import and a tiny figure), each round makes every plot
(figure, data, drawing and PNG file), and prints the medians over the rounds [ms of CPU time]:

* each plot, and their sum;
* the share of the PNG encoding in them: Pillow's encoder at the files' zlib level (what
  ``savefig`` uses) on the five drawn figures' pixels.

Another checkout's plots are timed with its sources first on the path (``PYTHONPATH=OTHER/src``).
"""

from __future__ import annotations

import argparse
import io
import statistics
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _cpu_ms(fn: Any, *args: Any) -> float:
    t0 = time.process_time()
    fn(*args)
    return (time.process_time() - t0) * 1e3


def _pixels(plots: Any, rec: Any, name: str, names: list[str]) -> list[Any]:
    """The RGBA pixels of each plot drawn on its canvas (the figures are drawn as for a file)."""
    import numpy as np
    from matplotlib.figure import Figure

    pixels: list[Any] = []
    save = plots._save

    def grab(fig: Figure, path: Any) -> Any:
        fig.canvas.draw()
        pixels.append(np.asarray(fig.canvas.buffer_rgba()).copy())
        return path

    plots._save = grab
    try:
        plots.plot_pngs(rec, name, names)
    finally:
        plots._save = save
    return pixels


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_example1.toml"))
    args = ap.parse_args()

    from PIL import Image

    from mecanav.runner import simulate
    from mecanav.scenario.config import load_scenario
    from mecanav.viz import plots
    from mecanav.viz.plot_workers import prepare

    sc = load_scenario(args.scenario)
    rec = simulate(sc)
    prepare()
    names = [p for p in plots.PLOTS if plots.plot_pngs(rec, sc.name, [p])]
    pixels = _pixels(plots, rec, sc.name, names)
    level = getattr(plots, "PNG_COMPRESS_LEVEL", 6)
    times: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for p in names:
            times.setdefault(p, []).append(_cpu_ms(plots.plot_pngs, rec, sc.name, [p]))

        def pillow() -> None:
            for a in pixels:
                Image.fromarray(a).save(
                    io.BytesIO(), format="png", compress_level=level, dpi=(120,) * 2
                )

        times.setdefault(f"of which PNG encoding (level {level})", []).append(_cpu_ms(pillow))
    times["sum of the plots"] = [sum(statistics.median(times[p]) for p in names)]
    print(f"{Path(args.scenario).name}: medians of {args.rounds} rounds, CPU ms")
    for key, values in times.items():
        print(f"  {key:30s} {statistics.median(values):7.1f}")


if __name__ == "__main__":
    main()
