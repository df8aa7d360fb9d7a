"""Figures of the reproduction report, drawn from recorded runs."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from mecanav.model.kinematics import wrap_angle
from mecanav.sim.recording import Recording

STYLES = {"free": ("0.55", "-"), "priority": ("C0", "-"), "priority_predictive": ("C3", "--"),
          "priority_active": ("C2", "-.")}  # fmt: skip
LABELS = {
    "free": "no obstacles",
    "priority": "priority (paper)",
    "priority_predictive": "priority_predictive",
    "priority_active": "priority_active (improved)",
}


def plot_tracking_side_by_side(runs: Mapping[str, Recording], path: Path, title: str) -> Path:
    """e_x, e_y, e_θ (desired − actual) against time for several runs of one example."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, rec in runs.items():
        color, style = STYLES.get(name, ("k", "-"))
        st, ref = rec.channels["state"][:, 0], rec.channels["ref"][:, 0]
        errs = (ref[:, 0] - st[:, 0], ref[:, 1] - st[:, 1], wrap_angle(ref[:, 2] - st[:, 2]))
        for ax, e in zip(axes, errs, strict=True):
            ax.plot(rec.t, e, style, color=color, lw=1.1, label=LABELS.get(name, name))
    for ax, lab in zip(axes, ("e_x [m]", "e_y [m]", "e_θ [rad]"), strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_paths_side_by_side(runs: Mapping[str, Recording], path: Path, title: str) -> Path:
    """Desired path, actual paths of several runs and the obstacles' paths."""
    fig, ax = plt.subplots(figsize=(8, 8))
    first = next(iter(runs.values()))
    pts = np.asarray(first.meta["reference_points_m"])
    ax.plot(pts[:, 0], pts[:, 1], "k:", lw=1.2, label="desired path")
    with_obs = [
        r for r in runs.values() if "obstacles" in r.channels and r.channels["obstacles"].shape[2]
    ]
    if with_obs:
        rec = max(with_obs, key=lambda r: len(r.t))
        radius = np.asarray(rec.meta["obstacle_radius_m"])[0]
        active = np.asarray(rec.meta["obstacle_active"])[0]
        for j in np.flatnonzero(active):
            track = rec.channels["obstacles"][:, 0, j]
            color = f"C{(j % 6) + 4}"
            moving = np.ptp(track, axis=0).max() > 1e-6
            if moving:
                ax.plot(track[:, 0], track[:, 1], "-", color=color, lw=0.8, alpha=0.6)
            ax.add_patch(
                Circle(track[0], radius[j], color=color, alpha=0.25 if moving else 0.6, lw=0)
            )
            ax.annotate(str(j + 1), track[0], ha="center", va="center", fontsize=8)
            ax.plot(
                [], [], "o", color=color, label=f"obstacle {j + 1}" + (" (start)" if moving else "")
            )
    for name, rec in runs.items():
        color, style = STYLES.get(name, ("k", "-"))
        xy = rec.channels["state"][:, 0, :2]
        ax.plot(xy[:, 0], xy[:, 1], style, color=color, lw=1.6, label=LABELS.get(name, name))
    ax.plot(*pts[0], "g^", ms=9)
    ax.plot(*pts[-1], "r*", ms=12)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
