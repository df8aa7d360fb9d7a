"""Figures of the benchmark report, drawn from stored rows and trajectories only.

* success rate against obstacle speed, one line per method × tracker, with Wilson intervals;
* success rate against approach bearing, a polar plot with the sonar cones shaded, so the
  blind sectors between them show;
* example trajectories: a family's first episodes, every method's path over the obstacles'.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from mecanav.bench.stats import wilson

SPEED_BINS = 6
"""Bins of obstacle speed in the success-vs-speed figure."""
BEARING_BIN_DEG = 15.0
"""Width of a bearing bin in the polar figure [deg]."""
EXAMPLE_MARGIN_M = 1.5
"""Margin around the path and the robot's paths in the example figures [m]."""


def _label(method: str, perception: str) -> str:
    return f"{method} / {perception}"


def _series(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    out: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["method"], r["perception"]), []).append(r)
    return out


def _binned_rates(
    values: np.ndarray, success: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(bin centres, rates, lower, upper) of the bins holding at least one value."""
    idx = np.clip(np.digitize(values, edges) - 1, 0, len(edges) - 2)
    centres, rates, lo, hi = [], [], [], []
    for b in range(len(edges) - 1):
        sel = idx == b
        n = int(sel.sum())
        if n == 0:
            continue
        k = int(success[sel].sum())
        a, c = wilson(k, n)
        centres.append(0.5 * (edges[b] + edges[b + 1]))
        rates.append(k / n)
        lo.append(a)
        hi.append(c)
    return np.array(centres), np.array(rates), np.array(lo), np.array(hi)


def plot_success_vs_speed(
    rows: Sequence[dict[str, Any]], robot_speed_m_s: float, title: str, path: Path
) -> Path | None:
    """Success rate against the fastest obstacle's speed; None if every obstacle is static."""
    speeds = np.array([r["obstacle_speed_m_s"] for r in rows], dtype=float)
    if not np.any(speeds > 0):
        return None
    lo, hi = speeds.min(), speeds.max()
    if hi - lo < 1e-6:
        lo, hi = lo - 0.025, hi + 0.025
    edges = np.linspace(lo, hi + 1e-9, SPEED_BINS + 1)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for j, ((method, perception), group) in enumerate(_series(rows).items()):
        v = np.array([r["obstacle_speed_m_s"] for r in group], dtype=float)
        ok = np.array([bool(r["success"]) for r in group])
        c, rate, lo, hi = _binned_rates(v, ok, edges)
        ax.errorbar(
            c + (j - 1) * 0.002,
            rate,
            yerr=np.clip([rate - lo, hi - rate], 0.0, None),  # rounding of k = n or k = 0
            marker="o",
            ms=4,
            capsize=2,
            lw=1.2,
            label=_label(method, perception),
        )
    ax.axvline(robot_speed_m_s, color="0.4", ls=":", lw=1)
    ax.text(robot_speed_m_s, 1.02, " robot speed", fontsize=8, color="0.3")
    ax.set_xlabel("fastest obstacle speed [m/s]")
    ax.set_ylabel("success rate (95 % Wilson)")
    ax.set_ylim(-0.03, 1.08)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _shade_sonar(ax: Any, sonar: dict[str, Any]) -> None:
    """Shade each sonar cone (pointing angle ± fov/2) on a polar axis."""
    half = math.radians(float(sonar["fov_deg"]) / 2)
    for k, p in enumerate(sonar["pointing_deg"]):
        a = math.radians(float(p))
        ax.bar(
            a,
            1.0,
            width=2 * half,
            bottom=0.0,
            color="C2",
            alpha=0.18,
            edgecolor="none",
            label="sonar cones (blind elsewhere)" if k == 0 else None,
        )


def plot_success_vs_bearing(
    rows: Sequence[dict[str, Any]], sonar: dict[str, Any] | None, title: str, path: Path
) -> Path | None:
    """Polar success rate against approach bearing (bars per bin, one per method × tracker,
    a sliver for 0); None if no row has a bearing."""
    rows = [r for r in rows if r.get("bearing_deg") is not None]
    if not rows:
        return None
    edges = np.arange(-180.0, 180.0 + BEARING_BIN_DEG, BEARING_BIN_DEG)
    fig = plt.figure(figsize=(6.4, 7.4))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    if sonar is not None and sonar.get("enabled", True):
        _shade_sonar(ax, sonar)
    series = _series(rows)
    width = math.radians(BEARING_BIN_DEG) / (len(series) + 1)
    for j, ((method, perception), group) in enumerate(series.items()):
        b = np.array([r["bearing_deg"] for r in group], dtype=float)
        ok = np.array([bool(r["success"]) for r in group])
        c, rate, _, _ = _binned_rates(b, ok, edges)
        theta = np.radians(c) + (j - (len(series) - 1) / 2) * width
        ax.bar(theta, np.maximum(rate, 0.015), width=width, color=f"C{j % 10}", alpha=0.85,
               label=_label(method, perception))  # fmt: skip
    ax.set_ylim(0, 1.0)
    ax.set_rlabel_position(200)
    ax.set_thetamin(-180)
    ax.set_thetamax(180)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=2)
    ax.set_title(f"{title}\nsuccess rate by approach bearing (0° ahead, +90° left)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_examples(
    trajectories: Sequence[dict[str, Any]],
    success: dict[tuple, bool],
    title: str,
    path: Path,
    max_examples: int = 3,
) -> Path | None:
    """The first episodes' paths of every method over the obstacles' tracks; None if none."""
    by_episode: dict[int, list[dict[str, Any]]] = {}
    for t in trajectories:
        by_episode.setdefault(int(t["episode"]), []).append(t)
    episodes = sorted(by_episode)[:max_examples]
    if not episodes:
        return None
    fig, axes = plt.subplots(1, len(episodes), figsize=(5.2 * len(episodes), 4.6), squeeze=False)
    for ax, episode in zip(axes[0], episodes, strict=True):
        _draw_episode(ax, by_episode[episode], success)
        ax.set_title(f"episode {episode} (✓ success, ✗ not)", fontsize=9)
        ax.legend(fontsize=6, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _draw_episode(ax: Any, runs: list[dict[str, Any]], success: dict[tuple, bool]) -> None:
    first = json.loads(runs[0]["data"])
    pts = np.asarray(first["path_m"])
    ax.plot(pts[:, 0], pts[:, 1], "k:", lw=1, label="path")
    longest = max((json.loads(r["data"]) for r in runs), key=lambda d: len(d["robot_m"]))
    for k, (track, radius) in enumerate(
        zip(longest["obstacles_m"], longest["obstacle_radius_m"], strict=True)
    ):
        track = np.asarray(track)
        color = f"C{(k % 5) + 5}"
        ax.plot(track[:, 0], track[:, 1], "-", color=color, lw=0.7, alpha=0.5)
        ax.add_patch(Circle(track[0], radius, color=color, alpha=0.3, lw=0))
    for j, r in enumerate(runs):
        data = json.loads(r["data"])
        xy = np.asarray(data["robot_m"])
        ok = success.get(tuple(r[c] for c in ("family", "episode", "method", "perception")))
        mark = "" if ok is None else (" ✓" if ok else " ✗")
        ax.plot(xy[:, 0], xy[:, 1], "-", color=f"C{j % 10}", lw=1.3, label=r["method"] + mark)
    ax.plot(*pts[0], "g^", ms=7)
    ax.plot(*pts[-1], "r*", ms=9)
    robot = np.vstack([pts, *(np.asarray(json.loads(r["data"])["robot_m"]) for r in runs)])
    lo, hi = robot.min(axis=0) - EXAMPLE_MARGIN_M, robot.max(axis=0) + EXAMPLE_MARGIN_M
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


__all__ = ["plot_examples", "plot_success_vs_bearing", "plot_success_vs_speed"]
