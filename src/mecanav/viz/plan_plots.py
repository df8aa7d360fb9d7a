"""Figures of a planned path and of the optimizer's convergence.

Figures are drawn on matplotlib's Agg canvas directly (no pyplot, no global backend switch, no
open figure left behind), so they work headless and do not disturb other plotting code.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.ticker import ScalarFormatter

from mecanav.planning.path_optimization import PlanResult
from mecanav.planning.visibility import shortest_path


def _new_figure(width_in: float, height_in: float) -> tuple[Figure, Axes]:
    """A figure on an Agg canvas with one axes."""
    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _draw_obstacles(ax: Axes, obstacles: np.ndarray, inflate_m: float) -> None:
    """Obstacles as filled discs, their inflated margins (robot radius + clearance) dashed."""
    for i, (x, y, r) in enumerate(obstacles):
        label = "obstacle" if i == 0 else None
        ax.add_patch(Circle((x, y), r, color="0.35", alpha=0.8, label=label))
        ax.add_patch(
            Circle(
                (x, y),
                r + inflate_m,
                fill=False,
                linestyle="--",
                color="0.5",
                label="inflated margin" if i == 0 else None,
            )
        )


def _yardstick_path(
    start: np.ndarray, goal: np.ndarray, obstacles: np.ndarray, inflate_m: float
) -> np.ndarray:
    """Exact shortest path with the same inflation, or an empty array when it is undefined."""
    if obstacles.shape[0] == 0:
        return np.stack([start, goal])
    circles = obstacles.copy()
    circles[:, 2] += inflate_m
    try:
        return shortest_path(start, goal, circles)
    except ValueError:
        return np.zeros((0, 2))


def plot_plan(
    result: PlanResult,
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray,
    robot_radius_m: float,
    clearance_m: float,
    path_file: str | Path,
) -> Path:
    """Plot obstacles, the planned path and the exact shortest path; save to a file.

    Args:
        result: The plan from `plan_path`.
        start: Start position (2,) [m].
        goal: Goal position (2,) [m].
        obstacles: Obstacles (K, 3) rows (x, y, radius) [m].
        robot_radius_m: Robot body radius [m].
        clearance_m: Clearance used by the planner [m].
        path_file: Output image file (format from its suffix).

    Returns:
        The path of the written file.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    obstacles = np.asarray(obstacles, float).reshape(-1, 3)
    inflate = robot_radius_m + clearance_m
    fig, ax = _new_figure(9, 5)
    _draw_obstacles(ax, obstacles, inflate)
    exact = _yardstick_path(start, goal, obstacles, inflate)
    if exact.shape[0]:
        ax.plot(*exact.T, color="tab:green", lw=1.5, label="visibility-graph optimum")
    ax.plot(*result.path.T, color="tab:blue", lw=2.0, label="ABC path")
    ax.plot(*result.waypoints.T, "o", color="tab:blue", ms=4, label="ABC vertices")
    ax.plot(*start, "s", color="black", ms=8, label="start")
    ax.plot(*goal, "*", color="tab:red", ms=12, label="goal")
    status = "" if result.feasible else "  (INFEASIBLE)"
    ax.set_title(
        f"ABC {result.length_m:.3f} m vs optimum {result.yardstick_length_m:.3f} m, "
        f"min clearance {result.min_clearance_m:.3f} m{status}"
    )
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8)
    out = Path(path_file)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    return out


def plot_convergence(history: np.ndarray, path_file: str | Path) -> Path:
    """Plot the best cost per cycle (log y when all costs are positive); save to a file.

    Args:
        history: Best cost after each cycle (N,).
        path_file: Output image file (format from its suffix).

    Returns:
        The path of the written file.
    """
    history = np.asarray(history, dtype=float).reshape(-1)
    fig, ax = _new_figure(6, 4)
    ax.plot(np.arange(1, history.size + 1), history, color="tab:blue")
    if history.size and np.all(history > 0) and np.all(np.isfinite(history)):
        ax.set_yscale("log")
        if history.max() < 10.0 * history.min():  # less than a decade: label the minor ticks
            ax.yaxis.set_major_formatter(ScalarFormatter())
            ax.yaxis.set_minor_formatter(ScalarFormatter())
    ax.set_xlabel("cycle")
    ax.set_ylabel("best cost")
    ax.set_title("ABC convergence" if history.size else "ABC convergence (no search)")
    ax.grid(True, alpha=0.3)
    out = Path(path_file)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    return out
