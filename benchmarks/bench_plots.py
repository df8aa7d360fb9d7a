"""The CPU time of the standard plots of one run, in one warm process: what a plot worker does.

Run: ``python benchmarks/bench_plots.py [--rounds 7] [--scenario FILE.toml]``

The scenario is simulated once; then, after :func:`mecanav.viz.plot_workers.prepare` (what a
plot worker does first: matplotlib's import and a tiny figure), each round makes every plot
twice, and prints the medians over the rounds [ms of CPU time]:

* each plot's frame (:data:`mecanav.viz.plots.FRAMES`: figure, axes, labels, title, grid and
  ticks, which the command's plot worker makes while the run goes on), and the rest (the
  data, the drawing and the PNG file), drawn into that frame;
* the same plot made whole, its frame included (as the library's ``plot_run`` does);
* the PNG encoding of the five drawn figures: Pillow's encoder at zlib level 1 (what
  ``savefig`` used) against :func:`mecanav.viz.png.encode_png`, on the same pixels.

With another checkout's sources first on the path (``PYTHONPATH=OTHER/src``) whose plots have
no frames, only each plot made whole is timed.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper_example1.toml"))
    args = ap.parse_args()

    import numpy as np
    from PIL import Image

    from mecanav.runner import simulate
    from mecanav.scenario.config import load_scenario
    from mecanav.viz import plots
    from mecanav.viz.plot_workers import prepare

    sc = load_scenario(args.scenario)
    rec = simulate(sc)
    prepare()
    names = [p for p in plots.PLOTS if plots.plot_pngs(rec, sc.name, [p])]
    times: dict[str, list[float]] = {}
    if not hasattr(plots, "FRAMES"):  # another checkout's plots: each made whole only
        for _ in range(args.rounds):
            for p in names:
                times.setdefault(f"{p}: whole", []).append(
                    _cpu_ms(plots.plot_pngs, rec, sc.name, [p])
                )
        _report(args, names, times, ("whole",))
        return
    from mecanav.viz.png import encode_png

    def add(key: str, ms: float) -> None:
        times.setdefault(key, []).append(ms)

    pixels: list[np.ndarray] = []
    grab = plots.png_bytes
    for r in range(args.rounds):
        for p in names:
            t0 = time.process_time()
            frame = plots.FRAMES[p](sc.name).make_ticks()
            add(f"{p}: frame", (time.process_time() - t0) * 1e3)
            add(f"{p}: the rest", _cpu_ms(plots.PLOTS[p], rec, io.BytesIO(), sc.name, frame))
            add(f"{p}: whole", _cpu_ms(plots.PLOTS[p], rec, io.BytesIO(), sc.name))
        if r == 0:
            plots.png_bytes = lambda fig: pixels.append(_drawn(fig)) or b""
            plots.plot_pngs(rec, sc.name, names)
            plots.png_bytes = grab

        def pillow() -> None:
            for a in pixels:
                Image.fromarray(a).save(
                    io.BytesIO(), format="png", compress_level=1, dpi=(120,) * 2
                )

        add("PNG encoding, Pillow level 1", _cpu_ms(pillow))
        add("PNG encoding, encode_png", _cpu_ms(lambda: [encode_png(a, 120) for a in pixels]))
    _report(args, names, times, ("frame", "the rest", "whole"))


def _report(
    args: argparse.Namespace, names: list[str], times: dict[str, list[float]], kinds: tuple
) -> None:
    """Print the medians, and each kind's sum over the plots."""
    for kind in kinds:
        total = sum(statistics.median(times[f"{p}: {kind}"]) for p in names)
        times[f"sum: {kind}"] = [total]
    print(f"{Path(args.scenario).name}: medians of {args.rounds} rounds, CPU ms")
    for key, values in times.items():
        print(f"  {key:34s} {statistics.median(values):7.1f}")


def _drawn(fig: Any) -> Any:
    """The RGBA pixels of a figure drawn on its canvas."""
    import numpy as np

    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


if __name__ == "__main__":
    main()
