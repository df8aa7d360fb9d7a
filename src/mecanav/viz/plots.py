"""Plots drawn only from a recorded run (one world)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from mecanav.model.kinematics import wrap_angle
from mecanav.sim.recording import Recording

WHEELS = ("FL", "FR", "RL", "RR")


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_path(rec: Recording, path: Path, title: str = "") -> Path:
    """Desired path, reference, actual path and obstacle paths, equal axes."""
    fig, ax = plt.subplots(figsize=(7, 7))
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
    ax.set_title(title or "Desired and actual path")
    return _save(fig, path)


def plot_tracking_errors(rec: Recording, path: Path, title: str = "") -> Path:
    """Tracking errors ex, ey [m] and e_theta [rad] against time (the paper's Figs. 7, 9)."""
    st, ref = rec.channels["state"][:, 0], rec.channels["ref"][:, 0]
    ex, ey = ref[:, 0] - st[:, 0], ref[:, 1] - st[:, 1]
    eth = wrap_angle(ref[:, 2] - st[:, 2])
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for ax, e, lab in zip(axes, (ex, ey, eth), ("e_x [m]", "e_y [m]", "e_θ [rad]"), strict=True):
        ax.plot(rec.t, e, lw=1.2)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title or "Tracking error (desired − actual)")
    return _save(fig, path)


def plot_wheels(rec: Recording, path: Path, title: str = "") -> Path:
    """Wheel speeds [rad/s] and applied wheel torques [N m] against time."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, name in enumerate(WHEELS):
        a1.plot(rec.t, rec.channels["wheel_speed"][:, 0, i], lw=1, label=name)
        a2.plot(rec.t, rec.channels["torque"][:, 0, i], lw=1, label=name)
    a1.set_ylabel("wheel speed [rad/s]")
    a2.set_ylabel("wheel torque [N m]")
    a2.set_xlabel("t [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        ax.legend(ncol=4, fontsize=8)
    a1.set_title(title or "Wheel speeds and torques")
    return _save(fig, path)


def plot_run(rec: Recording, out_dir: Path, name: str = "") -> list[Path]:
    """All standard plots of one world into ``out_dir``; returns the files written."""
    files = [
        plot_path(rec, out_dir / "path.png", f"{name}: desired and actual path" if name else ""),
        plot_tracking_errors(rec, out_dir / "tracking_error.png"),
        plot_wheels(rec, out_dir / "wheels.png"),
        plot_sonar(rec, out_dir / "sonar.png"),
        plot_estimates(rec, out_dir / "estimates.png"),
    ]
    return [f for f in files if f is not None]


def plot_sonar(rec: Recording, path: Path) -> Path | None:
    """Sonar ranges of each sensor against time (no-echo readings are left out)."""
    if "sonar" not in rec.channels:
        return None
    ranges, fired = rec.channels["sonar"][:, 0], rec.channels["fired"][:, 0]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for s in range(ranges.shape[1]):
        hit = fired[:, s] & np.isfinite(ranges[:, s])
        ax.plot(rec.t[hit], ranges[hit, s], ".", ms=3, label=f"sonar {s + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("range [m]")
    ax.set_title("Sonar ranges (no echo not shown)")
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


def plot_estimates(rec: Recording, path: Path) -> Path | None:
    """Estimated vs true obstacle paths, and estimated vs true obstacle speeds."""
    if "track_id" not in rec.channels or "obstacles" not in rec.channels:
        return None
    obs = rec.channels["obstacles"][:, 0]
    active = np.asarray(rec.meta["obstacle_active"])[0]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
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
    a1.set_title("Obstacle paths: true and tracked")
    a2.set_xlabel("t [s]")
    a2.set_ylabel("speed [m/s]")
    a2.set_title("Obstacle speed: true and tracked")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return _save(fig, path)
