"""Plots drawn only from a recorded run (one world), each chosen by name.

matplotlib is imported only when a plot is drawn, and figures are drawn on the Agg canvas
directly (no pyplot, no global backend switch) with fixed margins instead of a layout pass,
which halves the drawing time of a figure. The figure is drawn once and its pixels are
written by :func:`mecanav.viz.png.encode_png`. Each plot is made in two steps: its frame
(:data:`FRAMES`: figure, axes, labels, title, grid and ticks, which need no data), then its
data and the drawing (:data:`PLOTS`), so that a plot worker can make the frames while the run
goes on.
"""

from __future__ import annotations

import difflib
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.sim.recording import Recording

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

WHEELS = ("FL", "FR", "RL", "RR")
DPI = 120
"""Resolution of the PNG files [dots per inch]."""
PNG_COMPRESS_LEVEL = 1
"""zlib level of the PNG files, 0-9: level 1 with the "up" filter
(:mod:`mecanav.viz.png`) encodes Example 1's five plots in a third of the time Pillow took at
the same level (40 instead of 115 ms of CPU), for files 1.6 % larger (504 KB instead of
496 KB; 423 KB at Pillow's default level 6)."""


def _figure(width_in: float, height_in: float, margins: dict[str, float]) -> Figure:
    """A figure on an Agg canvas with fixed subplot margins (fractions of the figure)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(**margins)
    return fig


Target = Path | BinaryIO
"""Where a plot goes: a PNG file, or a binary stream."""


def png_bytes(fig: Figure) -> bytes:
    """The figure drawn once on its Agg canvas, as a PNG file (:func:`mecanav.viz.png.encode_png`)."""
    import matplotlib

    from mecanav.viz.png import encode_png

    fig.canvas.draw()
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    rgba = np.asarray(fig.canvas.buffer_rgba())
    return encode_png(rgba, DPI, PNG_COMPRESS_LEVEL, {"Software": software})


def _save(fig: Figure, path: Target) -> Target:
    data = png_bytes(fig)
    if isinstance(path, Path):
        path.write_bytes(data)
    else:
        path.write(data)
    return path


@dataclass
class Frame:
    """A plot's figure and axes made before its data: size, margins, axis labels, grid and
    title (and, made ahead, the tick artists: :meth:`make_ticks`)."""

    fig: Figure
    axes: tuple[Axes, ...]

    def make_ticks(self) -> Frame:
        """Make :data:`TICKS_AHEAD` major ticks on each axis now; returns the frame.

        matplotlib makes an axis's ticks (each two lines, a grid line and two labels) at its
        first drawing, about a third of a frame's making; made here, they are the same
        artists, so that a frame made ahead (by a plot worker while the run goes on) leaves
        only the data and the drawing for later. The pixels are the same either way."""
        for ax in self.axes:
            ax.xaxis.get_major_ticks(TICKS_AHEAD)
            ax.yaxis.get_major_ticks(TICKS_AHEAD)
        return self


TICKS_AHEAD = 10
"""Major ticks made ahead on each axis of a frame (an axis that needs more makes the rest as
it is drawn; an unused one is never drawn)."""


def _framed(fig: Figure, axes: Sequence[Axes]) -> Frame:
    return Frame(fig, tuple(axes))


def frame_path(title: str = "") -> Frame:
    """The frame of :func:`plot_path`: equal axes, x and y [m]."""
    fig = _figure(7, 7, {"left": 0.11, "right": 0.97, "bottom": 0.08, "top": 0.95})
    ax = fig.subplots()
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.set_title(title or "Desired and actual path", y=1.0)
    return _framed(fig, [ax])


def plot_path(rec: Recording, path: Target, title: str = "", frame: Frame | None = None) -> Target:
    """Desired path, reference, actual path and obstacle paths, equal axes."""
    from matplotlib.patches import Circle

    fr = frame or frame_path(title)
    (ax,) = fr.axes
    pts = np.asarray(rec.meta["reference_points_m"])
    ax.plot(pts[:, 0], pts[:, 1], "k--", lw=1, label="desired path")
    xy = rec.channels["state"][:, 0, :2]
    ax.plot(xy[:, 0], xy[:, 1], "C0", lw=1.8, label="actual path")
    obs = rec.channels.get("obstacles")
    if obs is not None and obs.shape[2]:
        radius = np.asarray(rec.meta["obstacle_radius_m"])[0]
        active = np.asarray(rec.meta["obstacle_active"])[0]
        for j in np.flatnonzero(active):
            track = obs[:, 0, j]
            color = f"C{(j % 8) + 1}"
            ax.plot(track[:, 0], track[:, 1], ":", color=color, lw=1)
            for idx in np.unique(np.linspace(0, len(track) - 1, 4).astype(int)):
                alpha = 0.15 + 0.6 * idx / max(len(track) - 1, 1)
                ax.add_patch(Circle(track[idx], radius[j], color=color, alpha=alpha, lw=0))
            ax.plot([], [], "o", color=color, label=f"obstacle {j + 1}")
    ax.plot(*pts[0], "g^", ms=9, label="start")
    ax.plot(*pts[-1], "r*", ms=12, label="goal")
    ax.legend(loc="best", fontsize=8)
    return _save(fr.fig, path)


def frame_tracking_errors(title: str = "") -> Frame:
    """The frame of :func:`plot_tracking_errors`: three axes over a shared time axis."""
    fig = _figure(8, 6.5, {"left": 0.1, "right": 0.98, "bottom": 0.08, "top": 0.95, "hspace": 0.1})
    axes = fig.subplots(3, 1, sharex=True)
    for ax, lab in zip(axes, ("e_x [m]", "e_y [m]", "e_θ [rad]"), strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title or "Tracking error (desired − actual)", y=1.0)
    return _framed(fig, axes)


def plot_tracking_errors(
    rec: Recording, path: Target, title: str = "", frame: Frame | None = None
) -> Target:
    """Tracking errors ex, ey [m] and e_theta [rad] against time (the paper's Figs. 7, 9)."""
    st, ref = rec.channels["state"][:, 0], rec.channels["ref"][:, 0]
    ex, ey = ref[:, 0] - st[:, 0], ref[:, 1] - st[:, 1]
    eth = wrap_angle(ref[:, 2] - st[:, 2])
    fr = frame or frame_tracking_errors(title)
    for ax, e in zip(fr.axes, (ex, ey, eth), strict=True):
        ax.plot(rec.t, e, lw=1.2)
    return _save(fr.fig, path)


def frame_wheels(title: str = "") -> Frame:
    """The frame of :func:`plot_wheels`: speeds over torques, a shared time axis."""
    fig = _figure(8, 6, {"left": 0.1, "right": 0.98, "bottom": 0.085, "top": 0.95, "hspace": 0.08})
    a1, a2 = fig.subplots(2, 1, sharex=True)
    a1.set_ylabel("wheel speed [rad/s]")
    a2.set_ylabel("wheel torque [N m]")
    a2.set_xlabel("t [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    a1.set_title(title or "Wheel speeds and torques", y=1.0)
    return _framed(fig, [a1, a2])


def plot_wheels(
    rec: Recording, path: Target, title: str = "", frame: Frame | None = None
) -> Target:
    """Wheel speeds [rad/s] and applied wheel torques [N m] against time."""
    fr = frame or frame_wheels(title)
    a1, a2 = fr.axes
    for i, name in enumerate(WHEELS):
        a1.plot(rec.t, rec.channels["wheel_speed"][:, 0, i], lw=1, label=name)
        a2.plot(rec.t, rec.channels["torque"][:, 0, i], lw=1, label=name)
    for ax in (a1, a2):
        ax.legend(ncol=4, fontsize=8)
    return _save(fr.fig, path)


def frame_sonar() -> Frame:
    """The frame of :func:`plot_sonar`: range [m] against time [s]."""
    fig = _figure(8, 4.5, {"left": 0.09, "right": 0.98, "bottom": 0.11, "top": 0.93})
    ax = fig.subplots()
    ax.set_xlabel("t [s]")
    ax.set_ylabel("range [m]")
    ax.set_title("Sonar ranges (no echo not shown)", y=1.0)
    ax.grid(alpha=0.3)
    return _framed(fig, [ax])


def plot_sonar(rec: Recording, path: Target, frame: Frame | None = None) -> Target | None:
    """Sonar ranges of each sensor against time (no-echo readings are left out)."""
    if "sonar" not in rec.channels:
        return None
    ranges, fired = rec.channels["sonar"][:, 0], rec.channels["fired"][:, 0]
    fr = frame or frame_sonar()
    (ax,) = fr.axes
    for s in range(ranges.shape[1]):
        hit = fired[:, s] & np.isfinite(ranges[:, s])
        ax.plot(rec.t[hit], ranges[hit, s], ".", ms=3, label=f"sonar {s + 1}")
    ax.legend(ncol=3, fontsize=8)
    return _save(fr.fig, path)


def _matched_tracks(rec: Recording, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Per tick, the estimate (position, velocity) of the track nearest true obstacle j (NaN if none)."""
    ids = rec.channels["track_id"][:, 0]
    pos, vel = rec.channels["track_pos"][:, 0], rec.channels["track_vel"][:, 0]
    truth = rec.channels["obstacles"][:, 0, j]
    d = np.linalg.norm(pos - truth[:, None, :], axis=2)
    d = np.where(ids >= 0, d, np.inf)
    best = np.argmin(d, axis=1)
    ok = np.take_along_axis(d, best[:, None], axis=1)[:, 0] < 0.5
    rows = np.arange(len(best))
    est_p = np.where(ok[:, None], pos[rows, best], np.nan)
    est_v = np.where(ok[:, None], vel[rows, best], np.nan)
    return est_p, est_v


def frame_estimates() -> Frame:
    """The frame of :func:`plot_estimates`: obstacle paths (equal axes) beside their speeds."""
    fig = _figure(12, 5, {"left": 0.06, "right": 0.99, "bottom": 0.1, "top": 0.93, "wspace": 0.18})
    a1, a2 = fig.subplots(1, 2)
    a1.set_aspect("equal")
    a1.set_xlabel("x [m]")
    a1.set_ylabel("y [m]")
    a1.set_title("Obstacle paths: true and tracked", y=1.0)
    a2.set_xlabel("t [s]")
    a2.set_ylabel("speed [m/s]")
    a2.set_title("Obstacle speed: true and tracked", y=1.0)
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    return _framed(fig, [a1, a2])


def plot_estimates(rec: Recording, path: Target, frame: Frame | None = None) -> Target | None:
    """Estimated vs true obstacle paths, and estimated vs true obstacle speeds."""
    if "track_id" not in rec.channels or "obstacles" not in rec.channels:
        return None
    obs = rec.channels["obstacles"][:, 0]
    active = np.asarray(rec.meta["obstacle_active"])[0]
    fr = frame or frame_estimates()
    a1, a2 = fr.axes
    xy = rec.channels["state"][:, 0, :2]
    a1.plot(xy[:, 0], xy[:, 1], color="0.6", lw=1, label="robot")
    dt = np.gradient(rec.t) if len(rec.t) > 1 else np.ones(1)
    for j in np.flatnonzero(active):
        color = f"C{(j % 8) + 1}"
        est_p, est_v = _matched_tracks(rec, j)
        a1.plot(
            obs[:, j, 0], obs[:, j, 1], "-", color=color, lw=1.2, label=f"obstacle {j + 1} true"
        )
        a1.plot(
            est_p[:, 0], est_p[:, 1], ".", color=color, ms=2, label=f"obstacle {j + 1} estimated"
        )
        true_speed = np.linalg.norm(np.gradient(obs[:, j], axis=0), axis=1) / dt
        a2.plot(rec.t, true_speed, "-", color=color, lw=1.2, label=f"{j + 1} true")
        a2.plot(
            rec.t, np.linalg.norm(est_v, axis=1), ".", color=color, ms=2, label=f"{j + 1} estimated"
        )
    for ax in (a1, a2):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return _save(fr.fig, path)


def _path_title(name: str) -> str:
    return f"{name}: desired and actual path" if name else ""


PlotFn = Callable[[Recording, Target, str, "Frame | None"], "Target | None"]
PLOTS: dict[str, PlotFn] = {
    "path": lambda rec, f, name, fr=None: plot_path(rec, f, _path_title(name), fr),
    "tracking_error": lambda rec, f, name, fr=None: plot_tracking_errors(rec, f, frame=fr),
    "wheels": lambda rec, f, name, fr=None: plot_wheels(rec, f, frame=fr),
    "sonar": lambda rec, f, name, fr=None: plot_sonar(rec, f, fr),
    "estimates": lambda rec, f, name, fr=None: plot_estimates(rec, f, fr),
}
"""The standard plots of one run, by name; each draws ``<name>.png`` (or nothing when the
run lacks its channels: ``sonar`` needs the sonars, ``estimates`` a tracker and obstacles),
into its frame from :data:`FRAMES` if one is given (made for the same run name)."""
FRAMES: dict[str, Callable[[str], Frame]] = {
    "path": lambda name: frame_path(_path_title(name)),
    "tracking_error": lambda name: frame_tracking_errors(),
    "wheels": lambda name: frame_wheels(),
    "sonar": lambda name: frame_sonar(),
    "estimates": lambda name: frame_estimates(),
}
"""The frame of each standard plot for a run name (made before the run's data is known; a
plot worker makes its ticks too, :meth:`Frame.make_ticks`)."""


def parse_plots(spec: str) -> tuple[str, ...]:
    """Plot names from ``all``, ``none`` or a comma-separated list of names.

    Raises:
        ValueError: for an unknown name, suggesting the nearest one.
    """
    spec = spec.strip()
    if spec == "all":
        return tuple(PLOTS)
    if spec == "none":
        return ()
    names = [n.strip() for n in spec.split(",") if n.strip()]
    if not names:
        raise ValueError("--plots: give all, none or a comma-separated list of plot names")
    for n in names:
        if n not in PLOTS:
            near = difflib.get_close_matches(n, list(PLOTS), n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ValueError(
                f"--plots: unknown plot {n!r}{hint} (plots: all, none, {', '.join(PLOTS)})"
            )
    return tuple(dict.fromkeys(names))


def plot_run(
    rec: Recording, out_dir: Path, name: str = "", plots: Sequence[str] | None = None
) -> list[Path]:
    """The plots named in ``plots`` (default: all of :data:`PLOTS`) of one world into ``out_dir``.

    Returns:
        The files written (a plot whose channels the run lacks writes none).
    """
    chosen = tuple(PLOTS) if plots is None else plots
    files: list[Any] = [PLOTS[p](rec, out_dir / f"{p}.png", name) for p in chosen]
    return [f for f in files if f is not None]


def plot_pngs(
    rec: Recording, name: str, plots: Sequence[str], frames: dict[str, Frame] | None = None
) -> dict[str, bytes]:
    """The PNG bytes of the plots named in ``plots``, by name (a plot whose channels the run
    lacks is left out); a plot whose frame is in ``frames`` (made by :data:`FRAMES` for
    ``name``) is drawn into it, and the frame is taken out of ``frames``."""
    frames = {} if frames is None else frames
    out = {}
    for p in plots:
        buf = io.BytesIO()
        if PLOTS[p](rec, buf, name, frames.pop(p, None)) is not None:
            out[p] = buf.getvalue()
    return out
