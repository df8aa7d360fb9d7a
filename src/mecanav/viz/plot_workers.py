"""The standard plots of a run drawn in two forked processes while the run is simulated.

:class:`PlotWorkers` forks one child as soon as it is made (before the simulation): the
child imports matplotlib and draws a tiny figure (fonts, the text layout), which are half the
cost of the plots, while the parent loads its kernels and simulates. When the recording is
ready, :meth:`PlotWorkers.submit` sends it to the child, which forks a second child (a copy,
matplotlib loaded) so that the plots are drawn two at a time on two cores, each taking the
next plot from a shared queue when done with the last (:func:`queue_order`); the PNG bytes come
back to the parent, which writes the files (:meth:`PlotWorkers.write`, into the run's temporary folder: see
:func:`mecanav.outputs.write_outputs`). The children follow :mod:`mecanav.forked`'s rules.

The files are the same as :func:`mecanav.viz.plots.plot_run`'s, byte for byte.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from mecanav import forked
from mecanav.entry import release_collector
from mecanav.forked import Forked
from mecanav.sim.recording import Recording

COST = {"path": 12, "tracking_error": 15, "wheels": 17, "sonar": 10, "estimates": 19}
"""Drawing time of each standard plot [10 ms], measured on Example 1, to share them out."""


def prepare() -> None:
    """Import matplotlib's figure, Agg canvas and patches, and draw a tiny figure with text;
    then end the command's start-up hold of the garbage collector in this process
    (:func:`mecanav.entry.release_collector`), before the plots are drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0], "k--", label="a")
    ax.add_patch(Circle((0.5, 0.5), 0.1))
    ax.set_title("θ −")
    ax.legend(fontsize=8)
    fig.canvas.draw()
    release_collector()


def share(plots: Sequence[str]) -> tuple[list[str], list[str]]:
    """The plots split in two groups whose drawing times (:data:`COST`) are the closest
    (the larger group first; ties go to the first such split in order)."""
    plots = list(plots)
    best: tuple[int, list[str], list[str]] | None = None
    for mask in range(2 ** len(plots)):
        a = [p for i, p in enumerate(plots) if mask >> i & 1]
        b = [p for i, p in enumerate(plots) if not mask >> i & 1]
        cost = (sum(COST.get(p, 15) for p in a), sum(COST.get(p, 15) for p in b))
        if cost[0] >= cost[1] and (best is None or cost[0] < best[0]):
            best = (cost[0], a, b)
    assert best is not None
    return best[1], best[2]


def queue_order(plots: Sequence[str]) -> list[str]:
    """The plots in the order the two workers take them from their shared queue: the order
    in which they would start them if each drew its group of :func:`share` in turn, taking
    :data:`COST` as the drawing times (ties: the first group's first).

    Taken so, the groups are those of :func:`share` when the times are as measured, and a
    worker that is slower than they say (a busy core) leaves its last plot to the other."""
    groups = share(plots)
    starts = []
    for g, group in enumerate(groups):
        t = 0
        for i, p in enumerate(group):
            starts.append((t, g, i, p))
            t += COST.get(p, 15)
    return [p for *_, p in sorted(starts)]


def _take(queue: int, rec: Recording, name: str, plots: Sequence[str]) -> dict[str, bytes]:
    """Draw plots taken from ``queue`` (a pipe's read end holding plot indices, one byte
    each, its write end closed) one at a time until it is empty (a one-byte read of a pipe
    goes to one reader only)."""
    from mecanav.viz.plots import plot_pngs

    pngs: dict[str, bytes] = {}
    while index := os.read(queue, 1):
        pngs |= plot_pngs(rec, name, [plots[index[0]]])
    return pngs


def _draw_shared(rec: Recording, name: str, plots: Sequence[str]) -> dict[str, bytes]:
    """In the first child: draw the plots here and in a forked copy, each taking the next
    plot from a shared queue (:func:`queue_order`) when it is done with the last."""
    order = queue_order(plots)
    if len(order) < 2:
        return _draw_all(rec, name, order)
    queue, fill = os.pipe()
    try:
        os.write(fill, bytes(range(len(order))))
        os.close(fill)
        with Forked(job=lambda: _take(queue, rec, name, order)) as other:
            pngs = _take(queue, rec, name, order)
            pngs |= other.result()
    finally:
        os.close(queue)
    return pngs


def _draw_all(rec: Recording, name: str, plots: Sequence[str]) -> dict[str, bytes]:
    """Draw ``plots`` here."""
    from mecanav.viz.plots import plot_pngs

    return plot_pngs(rec, name, plots)


class PlotWorkers:
    """A child that gets ready to draw now and draws a recording's plots when asked."""

    def __init__(self) -> None:
        """Fork the child (it imports matplotlib while the caller goes on)."""
        self._plots: tuple[str, ...] | None = None
        self._child: Forked | None = Forked(prepare)

    def submit(self, rec: Recording, name: str, plots: Sequence[str]) -> None:
        """Start drawing ``plots`` of ``rec`` (once only); :meth:`write` writes them."""
        if self._child is None or self._plots is not None:
            raise RuntimeError("these plot workers have been used or closed")
        self._plots = tuple(plots)
        self._child.send(_draw_shared, rec, name, self._plots)

    def write(self, out_dir: Path) -> list[Path]:
        """Wait for the plots submitted and write them into ``out_dir``; returns the files
        in the order of the plots asked for (a plot whose channels the run lacks writes
        none)."""
        if self._child is None or self._plots is None:
            raise RuntimeError("no plots were submitted to these plot workers")
        try:
            pngs = self._child.result()
        finally:
            self.close()
        files = []
        for p in self._plots:
            if p in pngs:
                path = Path(out_dir) / f"{p}.png"
                path.write_bytes(pngs[p])
                files.append(path)
        return files

    def close(self) -> None:
        """End the child (it has ended already if its plots were written)."""
        if self._child is not None:
            self._child.close()
            self._child = None

    def __enter__(self) -> PlotWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start_plot_workers(plots: Sequence[str]) -> PlotWorkers | None:
    """Plot workers getting ready to draw ``plots`` now; None when there is no plot to draw,
    no forking here (:func:`mecanav.forked.available`) or no process to be had."""
    if not plots or not forked.available():
        return None
    try:
        return PlotWorkers()
    except OSError:  # EAGAIN, ENOMEM: the plots are drawn by the caller
        return None
