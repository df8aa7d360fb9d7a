"""The PNG encoder of the plots: the canvas's exact pixels, its resolution and text."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from mecanav.viz.png import PNG_SIGNATURE, encode_png, filtered_rows


def test_a_png_decodes_to_the_same_pixels_with_its_dpi_and_text() -> None:
    rng = np.random.default_rng(3)
    rgba = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    rgba[10:20] = (255, 255, 255, 255)  # flat rows, as in a plot
    data = encode_png(rgba, 120, text={"Software": "test"})
    assert data.startswith(PNG_SIGNATURE)
    img = Image.open(io.BytesIO(data))
    img.load()
    assert img.mode == "RGBA" and img.size == (53, 37)
    assert np.array_equal(np.asarray(img), rgba)
    assert img.info["dpi"] == pytest.approx((120, 120), abs=0.05)  # whole pixels a metre
    assert img.info["Software"] == "test"


def test_the_up_filter_undone_gives_the_rows_back() -> None:
    rng = np.random.default_rng(4)
    rgba = rng.integers(0, 256, size=(5, 7, 4), dtype=np.uint8)
    raw = filtered_rows(rgba)
    assert raw.shape == (5, 1 + 7 * 4) and (raw[:, 0] == 2).all()
    assert np.array_equal(np.cumsum(raw[:, 1:], axis=0, dtype=np.uint8), rgba.reshape(5, -1))


def test_only_rgba_images_are_encoded() -> None:
    with pytest.raises(ValueError, match="RGBA"):
        encode_png(np.zeros((4, 4, 3), np.uint8), 100)


def test_a_figure_has_the_pixels_matplotlib_saves() -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from mecanav.viz.plots import DPI, png_bytes

    fig = Figure(figsize=(3, 2), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(np.linspace(0, 1, 500), np.sin(np.linspace(0, 20, 500)), lw=1.2, label="sin")
    ax.set_title("θ − e_x [m]")
    ax.legend()
    saved = io.BytesIO()
    fig.savefig(saved, dpi=DPI, format="png")
    ours = np.asarray(Image.open(io.BytesIO(png_bytes(fig))))
    theirs = np.asarray(Image.open(io.BytesIO(saved.getvalue())).convert("RGBA"))
    assert ours.shape == (2 * DPI, 3 * DPI, 4)
    assert np.array_equal(ours, theirs)
