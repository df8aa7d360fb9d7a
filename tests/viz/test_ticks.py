"""Only the ticks in view are made (mecanav.viz.ticks): the same PNG bytes, fewer ticks."""

from __future__ import annotations

import io

import numpy as np
import pytest

from mecanav.viz.ticks import InView, in_view_only


def _figure(wrap: bool, y: np.ndarray, ylim: tuple[float, float] | None) -> tuple[bytes, list]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 4))
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(2, 1, sharex=True)
    t = np.linspace(0.0, 37.5, 300)
    a1.plot(t, y)
    a2.plot(t, 100 + 0.001 * y)  # an offset on the axis
    if ylim is not None:
        a1.set_ylim(*ylim)
    a1.grid(alpha=0.3)
    if wrap:
        in_view_only(fig)
        in_view_only(fig)  # once only
        assert not isinstance(a1.xaxis.get_major_locator().base, InView)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=60)
    made = [len(ax.xaxis.majorTicks) + len(ax.yaxis.majorTicks) for ax in (a1, a2)]
    return buf.getvalue(), made


@pytest.mark.parametrize(
    ("scale", "ylim"), [(0.004, None), (15.0, None), (1.0, (0.2, 0.3)), (1.0, (0.25, 0.26))]
)
def test_same_pixels_fewer_ticks(scale: float, ylim: tuple[float, float] | None) -> None:
    y = scale * np.sin(np.linspace(0.0, 9.0, 300))
    plain, made_plain = _figure(False, y, ylim)
    wrapped, made_wrapped = _figure(True, y, ylim)
    assert wrapped == plain
    assert sum(made_wrapped) < sum(made_plain)


def test_positions_in_view_or_all_when_fewer_than_two() -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FixedLocator

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.set_xlim(0.0, 10.0)
    ax.xaxis.set_major_locator(InView(FixedLocator([-5.0, 0.0, 5.0, 10.0, 15.0])))
    assert list(ax.xaxis.get_major_locator()()) == [0.0, 5.0, 10.0]
    ax.set_xlim(10.0, 0.0)  # inverted
    assert list(ax.xaxis.get_major_locator()()) == [0.0, 5.0, 10.0]
    ax.set_xlim(1.0, 6.0)  # one in view: all, as without the wrapper
    assert list(ax.xaxis.get_major_locator()()) == [-5.0, 0.0, 5.0, 10.0, 15.0]
