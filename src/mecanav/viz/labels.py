"""Frame labels drawn once per distinct state and pasted back: a clock and a mode badge.

Drawing text is the costliest part of a matplotlib frame. A label that takes few states (a
mode word, one digit of a fixed-width clock) is drawn the first time a state occurs, its pixels
are kept, and later frames paste them back in place of drawing it again.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.font_manager import FontProperties
from matplotlib.patches import Rectangle
from matplotlib.transforms import Bbox

BADGE_ALPHA = 0.35
"""Opacity of the badge's colour over the white figure."""


class RegionCache:
    """Pixels of a canvas region per key, drawn on first use and pasted afterwards."""

    def __init__(self, canvas: FigureCanvasAgg) -> None:
        self.canvas = canvas
        self._regions: dict[Any, Any] = {}

    def paste(self, key: Any, bbox: Bbox, draw: Callable[[], None]) -> None:
        """Paste the region kept for ``key``; without one, ``draw`` it and keep ``bbox``."""
        region = self._regions.get(key)
        if region is None:
            draw()
            self._regions[key] = self.canvas.copy_from_bbox(bbox)
        else:
            self.canvas.restore_region(region)


class Clock:
    """A right-aligned fixed-width number, one cached cell a character.

    Args:
        fig: The figure (its canvas must be an Agg canvas).
        right_px: Display x of the right edge of the last cell [px].
        y_px: Display y of the text's centre [px].
        width: Number of character cells.
        fontsize: Font size [pt].
    """

    def __init__(self, fig: Any, right_px: float, y_px: float, width: int, fontsize: float):
        self.width = width
        self.cache = RegionCache(fig.canvas)
        prop = FontProperties(family="monospace", size=fontsize)
        w, h, _ = fig.canvas.get_renderer().get_text_width_height_descent("0", prop, False)
        self.cell_px = int(w) + 1
        self.x0 = round(right_px) - width * self.cell_px
        self.y0, self.y1 = int(y_px - h), int(y_px + h)
        self.text = fig.text(0, y_px, "", fontproperties=prop, ha="center", va="center",
                             transform=None)  # fmt: skip
        self.text.set_animated(True)
        self.fig = fig
        self._shown: list[str | None] = [None] * width

    def draw(self, value: str) -> None:
        """Draw ``value`` right-aligned in the cells (longer values keep their last cells).

        Only the cells whose character differs from the last one drawn are pasted: the caller
        must not paint over the clock between draws.
        """
        value = value.rjust(self.width)[-self.width :]
        renderer = self.fig.canvas.get_renderer()
        for i, char in enumerate(value):
            if self._shown[i] == char:
                continue
            self._shown[i] = char
            x = self.x0 + i * self.cell_px
            bbox = Bbox([[x, self.y0], [x + self.cell_px, self.y1]])

            def draw_char(char: str = char, x: int = x) -> None:
                self.text.set_text(char)
                self.text.set_x(x + self.cell_px / 2)
                self.text.draw(renderer)

            self.cache.paste((i, char), bbox, draw_char)


class Badge:
    """A coloured box with a word, cached per (word, colour)."""

    def __init__(self, fig: Any, rect: tuple[float, float, float, float], fontsize: float):
        self.fig = fig
        self.cache = RegionCache(fig.canvas)
        x, y, w, h = rect
        self.box = Rectangle((x, y), w, h, transform=fig.transFigure, lw=0, alpha=BADGE_ALPHA)
        self.text = fig.text(x + 0.005, y + h / 2, "", fontsize=fontsize, va="center")
        for artist in (self.box, self.text):
            artist.set_animated(True)
        fig.add_artist(self.box)
        size = fig.canvas.get_width_height()
        self.bbox = Bbox.from_bounds(x * size[0], y * size[1], w * size[0], h * size[1])
        self._shown: tuple[str, str] | None = None

    def draw(self, word: str, colour: str) -> None:
        """Draw the badge with ``word`` on ``colour`` (nothing to do if it shows them already)."""
        if self._shown == (word, colour):
            return
        self._shown = (word, colour)
        renderer = self.fig.canvas.get_renderer()

        def draw_badge() -> None:
            self.box.set_facecolor(colour)
            self.text.set_text(word)
            self.box.draw(renderer)
            self.text.draw(renderer)

        self.cache.paste((word, colour), self.bbox, draw_badge)
