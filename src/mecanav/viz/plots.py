"""Plots drawn only from a recorded run (one world), each chosen by name.

matplotlib is imported only when a plot is drawn, and figures are drawn on the Agg canvas
directly (no pyplot, no global backend switch) with fixed margins instead of a layout pass,
which halves the drawing time of a figure.
"""

from __future__ import annotations

import difflib
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, NamedTuple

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
"""zlib level of the PNG files, 0-9: 1 encodes in about half the time of Pillow's default
(6), for files about 18 % larger (Example 1's five plots: 497 KB instead of 423 KB; the
same pixels)."""


def _figure(width_in: float, height_in: float, margins: dict[str, float]) -> Figure:
    """A figure on an Agg canvas with fixed subplot margins (fractions of the figure)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(**margins)
    return fig


Target = Path | BinaryIO
"""Where a plot goes: a PNG file, or a binary stream."""


def _save(fig: Figure, path: Target) -> Target:
    fig.savefig(path, dpi=DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path


@dataclass
class Frame:
    """A plot's figure with what does not depend on the run (axes, labels, title, grid)."""

    fig: Figure
    axes: tuple[Axes, ...]


def _path_frame(title: str) -> Frame:
    fig = _figure(7, 7, {"left": 0.11, "right": 0.97, "bottom": 0.08, "top": 0.95})
    ax = fig.subplots()
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.set_title(title or "Desired and actual path")
    return Frame(fig, (ax,))


def _path_fill(frame: Frame, rec: Recording) -> bool:
    from matplotlib.patches import Circle

    (ax,) = frame.axes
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
    return True


def _tracking_frame(title: str) -> Frame:
    fig = _figure(8, 6.5, {"left": 0.1, "right": 0.98, "bottom": 0.08, "top": 0.95, "hspace": 0.1})
    axes = fig.subplots(3, 1, sharex=True)
    for ax, lab in zip(axes, ("e_x [m]", "e_y [m]", "e_θ [rad]"), strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title or "Tracking error (desired − actual)")
    return Frame(fig, tuple(axes))


def _tracking_fill(frame: Frame, rec: Recording) -> bool:
    st, ref = rec.channels["state"][:, 0], rec.channels["ref"][:, 0]
    ex, ey = ref[:, 0] - st[:, 0], ref[:, 1] - st[:, 1]
    eth = wrap_angle(ref[:, 2] - st[:, 2])
    for ax, e in zip(frame.axes, (ex, ey, eth), strict=True):
        ax.plot(rec.t, e, lw=1.2)
    return True


def _wheels_frame(title: str) -> Frame:
    fig = _figure(8, 6, {"left": 0.1, "right": 0.98, "bottom": 0.085, "top": 0.95, "hspace": 0.08})
    a1, a2 = fig.subplots(2, 1, sharex=True)
    a1.set_ylabel("wheel speed [rad/s]")
    a2.set_ylabel("wheel torque [N m]")
    a2.set_xlabel("t [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    a1.set_title(title or "Wheel speeds and torques")
    return Frame(fig, (a1, a2))


def _wheels_fill(frame: Frame, rec: Recording) -> bool:
    a1, a2 = frame.axes
    for i, name in enumerate(WHEELS):
        a1.plot(rec.t, rec.channels["wheel_speed"][:, 0, i], lw=1, label=name)
        a2.plot(rec.t, rec.channels["torque"][:, 0, i], lw=1, label=name)
    for ax in (a1, a2):
        ax.legend(ncol=4, fontsize=8)
    return True


def _sonar_frame(title: str) -> Frame:
    fig = _figure(8, 4.5, {"left": 0.09, "right": 0.98, "bottom": 0.11, "top": 0.93})
    ax = fig.subplots()
    ax.set_xlabel("t [s]")
    ax.set_ylabel("range [m]")
    ax.set_title(title or "Sonar ranges (no echo not shown)")
    ax.grid(alpha=0.3)
    return Frame(fig, (ax,))


def _sonar_fill(frame: Frame, rec: Recording) -> bool:
    if "sonar" not in rec.channels:
        return False
    (ax,) = frame.axes
    ranges, fired = rec.channels["sonar"][:, 0], rec.channels["fired"][:, 0]
    for s in range(ranges.shape[1]):
        hit = fired[:, s] & np.isfinite(ranges[:, s])
        ax.plot(rec.t[hit], ranges[hit, s], ".", ms=3, label=f"sonar {s + 1}")
    ax.legend(ncol=3, fontsize=8)
    return True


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


def _estimates_frame(title: str) -> Frame:
    fig = _figure(12, 5, {"left": 0.06, "right": 0.99, "bottom": 0.1, "top": 0.93, "wspace": 0.18})
    a1, a2 = fig.subplots(1, 2)
    a1.set_aspect("equal")
    a1.set_xlabel("x [m]")
    a1.set_ylabel("y [m]")
    a1.set_title("Obstacle paths: true and tracked")
    a2.set_xlabel("t [s]")
    a2.set_ylabel("speed [m/s]")
    a2.set_title("Obstacle speed: true and tracked")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    return Frame(fig, (a1, a2))


def _estimates_fill(frame: Frame, rec: Recording) -> bool:
    if "track_id" not in rec.channels or "obstacles" not in rec.channels:
        return False
    a1, a2 = frame.axes
    obs = rec.channels["obstacles"][:, 0]
    active = np.asarray(rec.meta["obstacle_active"])[0]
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
    return True


class Plot(NamedTuple):
    """A standard plot in two parts: its frame, which needs only the run's name, and what the
    run's data add to it (False: the run lacks the channels, and no file is drawn)."""

    frame: Callable[[str], Frame]
    fill: Callable[[Frame, Recording], bool]


PLOTS: dict[str, Plot] = {
    "path": Plot(
        lambda name: _path_frame(f"{name}: desired and actual path" if name else ""), _path_fill
    ),
    "tracking_error": Plot(lambda name: _tracking_frame(""), _tracking_fill),
    "wheels": Plot(lambda name: _wheels_frame(""), _wheels_fill),
    "sonar": Plot(lambda name: _sonar_frame(""), _sonar_fill),
    "estimates": Plot(lambda name: _estimates_frame(""), _estimates_fill),
}
"""The standard plots of one run, by name; each draws ``<name>.png`` (or nothing when the
run lacks its channels: ``sonar`` needs the sonars, ``estimates`` a tracker and obstacles)."""


def _drawn(
    frame: Frame, fill: Callable[[Frame, Recording], bool], rec: Recording, to: Target
) -> Target | None:
    """The frame filled with the run's data and saved to ``to`` (None: the run lacks them)."""
    return _save(frame.fig, to) if fill(frame, rec) else None


def plot_path(rec: Recording, path: Target, title: str = "") -> Target:
    """Desired path, reference, actual path and obstacle paths, equal axes."""
    return _drawn(_path_frame(title), _path_fill, rec, path)


def plot_tracking_errors(rec: Recording, path: Target, title: str = "") -> Target:
    """Tracking errors ex, ey [m] and e_theta [rad] against time (the paper's Figs. 7, 9)."""
    return _drawn(_tracking_frame(title), _tracking_fill, rec, path)


def plot_wheels(rec: Recording, path: Target, title: str = "") -> Target:
    """Wheel speeds [rad/s] and applied wheel torques [N m] against time."""
    return _drawn(_wheels_frame(title), _wheels_fill, rec, path)


def plot_sonar(rec: Recording, path: Target) -> Target | None:
    """Sonar ranges of each sensor against time (no-echo readings are left out)."""
    return _drawn(_sonar_frame(""), _sonar_fill, rec, path)


def plot_estimates(rec: Recording, path: Target) -> Target | None:
    """Estimated vs true obstacle paths, and estimated vs true obstacle speeds."""
    return _drawn(_estimates_frame(""), _estimates_fill, rec, path)


def ready_frames(name: str, plots: Sequence[str]) -> dict[str, Frame]:
    """The frames of ``plots`` for a run called ``name``, each drawn once empty.

    The first drawing of a figure makes its tick objects, lays out its texts and fills
    matplotlib's caches; done before the run's data are in (by a plot worker while the run is
    simulated), it leaves less to do once they are. A frame drawn so gives the same PNG
    bytes when filled as a fresh one.
    """
    frames = {p: PLOTS[p].frame(name) for p in plots}
    for frame in frames.values():
        frame.fig.canvas.draw()
    return frames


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
    files: list[Any] = [
        _drawn(PLOTS[p].frame(name), PLOTS[p].fill, rec, out_dir / f"{p}.png") for p in chosen
    ]
    return [f for f in files if f is not None]


def plot_pngs(
    rec: Recording, name: str, plots: Sequence[str], frames: dict[str, Frame] | None = None
) -> dict[str, bytes]:
    """The PNG bytes of the plots named in ``plots``, by name (a plot whose channels the run
    lacks is left out); ``frames`` (from :func:`ready_frames`, each used once) are filled
    instead of new ones where given."""
    out = {}
    for p in plots:
        buf = io.BytesIO()
        frame = frames.pop(p) if frames and p in frames else PLOTS[p].frame(name)
        if _drawn(frame, PLOTS[p].fill, rec, buf) is not None:
            out[p] = buf.getvalue()
    return out
