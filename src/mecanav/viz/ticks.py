"""Tick locators that give only the ticks in view: the standard plots' ticks made for nothing
left out (imports matplotlib; :mod:`mecanav.viz.plots` imports this when it draws).

matplotlib's default locator gives tick positions a step beyond both ends of the view, and
the axis makes a tick (two tick lines, a grid line, two labels: about half a millisecond) for
each position before it leaves out those outside the view when it draws: about two ticks of
ten an axis made for nothing. :class:`InView` passes on the positions in view only, and the
PNG files keep their bytes: the ticks drawn are the same, and so are their labels (the
formatter's offset and scale are taken from the positions in view already, and its number of
decimals is the fewest that writes every position exactly, which the positions beyond the
ends, one step further, do not change). Where fewer than two positions are in view, all are
passed on, as the formatter then reads the view's ends instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.ticker import Locator

VIEW_RTOL = 1e-10
"""Relative tolerance of "in view" (of the view's width), as matplotlib's axis uses to choose
the ticks it draws."""


class InView(Locator):
    """The positions of locator ``base`` inside the axis' view interval (its ends included)."""

    def __init__(self, base: Locator) -> None:
        """Wrap ``base`` (its axis is this locator's)."""
        self.base = base

    def set_axis(self, axis: Any) -> None:
        """Set the axis of this locator and of ``base``."""
        super().set_axis(axis)
        self.base.set_axis(axis)

    def __call__(self) -> Any:
        """The base's positions in view (all of them when fewer than two are)."""
        locs = np.asarray(self.base())
        lo, hi = sorted(self.axis.get_view_interval())
        tol = (hi - lo) * VIEW_RTOL
        keep = (locs >= lo - tol) & (locs <= hi + tol)
        return locs[keep] if np.count_nonzero(keep) >= 2 else locs

    def tick_values(self, vmin: float, vmax: float) -> Any:
        """The base's positions for a view from ``vmin`` to ``vmax``."""
        return self.base.tick_values(vmin, vmax)

    def view_limits(self, vmin: float, vmax: float) -> Any:
        """The base's view limits."""
        return self.base.view_limits(vmin, vmax)

    def nonsingular(self, v0: float, v1: float) -> Any:
        """The base's nonsingular range."""
        return self.base.nonsingular(v0, v1)


def in_view_only(fig: Any) -> None:
    """Wrap the major locator of every axis of ``fig`` in :class:`InView` (once: axes that
    share an axis share its locator)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            locator = axis.get_major_locator()
            if not isinstance(locator, InView):
                axis.set_major_locator(InView(locator))
