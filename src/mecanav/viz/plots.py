"""Plots drawn only from a recorded run (one world), each chosen by name.

matplotlib is imported only when a plot is drawn, and figures are drawn on the Agg canvas
directly (no pyplot, no global backend switch) with fixed margins instead of a layout pass,
which halves the drawing time of a figure.
"""

from __future__ import annotations

import difflib
import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from mecanav.model.kinematics import wrap_angle
from mecanav.sim.recording import Recording

if TYPE_CHECKING:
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
    """Draw ``fig`` (its axes making the ticks in view only: :mod:`mecanav.viz.ticks`) and
    write it as PNG."""
    from mecanav.viz.ticks import in_view_only

    in_view_only(fig)
    fig.savefig(path, dpi=DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path


def plot_path(rec: Recording, path: Target, title: str = "") -> Target:
    """Desired path, reference, actual path and obstacle paths, equal axes."""
    from matplotlib.patches import Circle

    fig = _figure(7, 7, {"left": 0.11, "right": 0.97, "bottom": 0.08, "top": 0.95})
    ax = fig.subplots()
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
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "Desired and actual path", y=1.0)
    return _save(fig, path)


def plot_tracking_errors(rec: Recording, path: Target, title: str = "") -> Target:
    """Tracking errors ex, ey [m] and e_theta [rad] against time (the paper's Figs. 7, 9)."""
    st, ref = rec.channels["state"][:, 0], rec.channels["ref"][:, 0]
    ex, ey = ref[:, 0] - st[:, 0], ref[:, 1] - st[:, 1]
    eth = wrap_angle(ref[:, 2] - st[:, 2])
    fig = _figure(8, 6.5, {"left": 0.1, "right": 0.98, "bottom": 0.08, "top": 0.95, "hspace": 0.1})
    axes = fig.subplots(3, 1, sharex=True)
    for ax, e, lab in zip(axes, (ex, ey, eth), ("e_x [m]", "e_y [m]", "e_θ [rad]"), strict=True):
        ax.plot(rec.t, e, lw=1.2)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title or "Tracking error (desired − actual)", y=1.0)
    return _save(fig, path)


def plot_wheels(rec: Recording, path: Target, title: str = "") -> Target:
    """Wheel speeds [rad/s] and applied wheel torques [N m] against time."""
    fig = _figure(8, 6, {"left": 0.1, "right": 0.98, "bottom": 0.085, "top": 0.95, "hspace": 0.08})
    a1, a2 = fig.subplots(2, 1, sharex=True)
    for i, name in enumerate(WHEELS):
        a1.plot(rec.t, rec.channels["wheel_speed"][:, 0, i], lw=1, label=name)
        a2.plot(rec.t, rec.channels["torque"][:, 0, i], lw=1, label=name)
    a1.set_ylabel("wheel speed [rad/s]")
    a2.set_ylabel("wheel torque [N m]")
    a2.set_xlabel("t [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        ax.legend(ncol=4, fontsize=8)
    a1.set_title(title or "Wheel speeds and torques", y=1.0)
    return _save(fig, path)


def plot_sonar(rec: Recording, path: Target) -> Target | None:
    """Sonar ranges of each sensor against time (no-echo readings are left out)."""
    if "sonar" not in rec.channels:
        return None
    ranges, fired = rec.channels["sonar"][:, 0], rec.channels["fired"][:, 0]
    fig = _figure(8, 4.5, {"left": 0.09, "right": 0.98, "bottom": 0.11, "top": 0.93})
    ax = fig.subplots()
    for s in range(ranges.shape[1]):
        hit = fired[:, s] & np.isfinite(ranges[:, s])
        ax.plot(rec.t[hit], ranges[hit, s], ".", ms=3, label=f"sonar {s + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("range [m]")
    ax.set_title("Sonar ranges (no echo not shown)", y=1.0)
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize=8)
    return _save(fig, path)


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


def plot_estimates(rec: Recording, path: Target) -> Target | None:
    """Estimated vs true obstacle paths, and estimated vs true obstacle speeds."""
    if "track_id" not in rec.channels or "obstacles" not in rec.channels:
        return None
    obs = rec.channels["obstacles"][:, 0]
    active = np.asarray(rec.meta["obstacle_active"])[0]
    fig = _figure(12, 5, {"left": 0.06, "right": 0.99, "bottom": 0.1, "top": 0.93, "wspace": 0.18})
    a1, a2 = fig.subplots(1, 2)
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
    a1.set_aspect("equal")
    a1.set_xlabel("x [m]")
    a1.set_ylabel("y [m]")
    a1.set_title("Obstacle paths: true and tracked", y=1.0)
    a2.set_xlabel("t [s]")
    a2.set_ylabel("speed [m/s]")
    a2.set_title("Obstacle speed: true and tracked", y=1.0)
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return _save(fig, path)


PlotFn = Callable[[Recording, Target, str], "Target | None"]
PLOTS: dict[str, PlotFn] = {
    "path": lambda rec, f, name: plot_path(
        rec, f, f"{name}: desired and actual path" if name else ""
    ),
    "tracking_error": lambda rec, f, name: plot_tracking_errors(rec, f),
    "wheels": lambda rec, f, name: plot_wheels(rec, f),
    "sonar": lambda rec, f, name: plot_sonar(rec, f),
    "estimates": lambda rec, f, name: plot_estimates(rec, f),
}
"""The standard plots of one run, by name; each draws ``<name>.png`` (or nothing when the
run lacks its channels: ``sonar`` needs the sonars, ``estimates`` a tracker and obstacles)."""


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


def plot_pngs(rec: Recording, name: str, plots: Sequence[str]) -> dict[str, bytes]:
    """The PNG bytes of the plots named in ``plots``, by name (a plot whose channels the run
    lacks is left out)."""
    out = {}
    for p in plots:
        buf = io.BytesIO()
        if PLOTS[p](rec, buf, name) is not None:
            out[p] = buf.getvalue()
    return out
