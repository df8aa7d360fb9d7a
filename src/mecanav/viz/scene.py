"""The animated top view of one recorded run: static layer drawn once, moving artists updated.

A :class:`Scene` draws the desired path, axes and legend once into a background; each frame
restores that background and draws only the artists that move (robot body with its heading
and wheels, trail, sonar cones and echoes, obstacles, tracks with velocity arrows and
covariance ellipses, clock and mode), then hands back the pixels. Nothing is recomputed from a
simulation: every artist comes from :class:`~mecanav.viz.run_files.RunFiles`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from mecanav.viz.labels import Badge, Clock
from mecanav.viz.run_files import RunFiles

MODE_COLOURS = {
    "tracking": "#2ca02c",
    "avoiding": "#ff7f0e",
    "returning": "#1f77b4",
    "stopped": "#d62728",
}
"""Robot body colour of each planner mode (opaque, so that a frame shows it exactly)."""
OTHER_MODE_COLOUR = "#8c564b"
"""Body colour of a mode without an entry in :data:`MODE_COLOURS`, and of runs without modes."""
OBSTACLE_COLOUR = "#7f7f7f"
TRACK_COLOUR = "#9467bd"
CONE_ECHO = to_rgba("#17becf", 0.45)
"""Face of a cone that fired and heard an echo."""
CONE_SILENT = to_rgba("#17becf", 0.04)
"""Face of a cone that fired and heard nothing."""
CONE_IDLE = (0.0, 0.0, 0.0, 0.0)
CONE_EDGE = to_rgba("#17becf", 0.3)
OBSTACLE_FACE = to_rgba(OBSTACLE_COLOUR, 0.6)
OBSTACLE_EDGE = to_rgba("0.3")
ELLIPSE_FACE = to_rgba(TRACK_COLOUR, 0.15)
WHEEL_COLOUR = "#202020"
TRAIL_COLOUR = "#404040"
PATH_COLOUR = "#a0a0a0"
ELLIPSE_SIGMA = 2.0
"""Covariance ellipses are drawn at this many standard deviations."""
ARROW_HORIZON_S = 1.0
"""A velocity arrow is the distance the track covers in this time [s]."""
IDLE_CONE_LENGTH_M = 0.5
"""Length of the outline of a cone that has not fired lately [m]."""
_CIRCLE = np.stack(
    [np.cos(np.linspace(0, 2 * np.pi, 49)), np.sin(np.linspace(0, 2 * np.pi, 49))], axis=1
)
_ARC = np.linspace(-1.0, 1.0, 9)


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _view_limits(run: RunFiles, margin_m: float) -> tuple[float, float, float, float]:
    """xmin, xmax, ymin, ymax covering the path, the robot and the obstacles near them."""
    pts = [run.desired_path_m, run.pose[:, :2]]
    lo, hi = np.min(np.vstack(pts), axis=0), np.max(np.vstack(pts), axis=0)
    if run.obstacles is not None and run.obstacles.size:
        active = run.obstacle_active
        obs = run.obstacles[:, active[: run.obstacles.shape[1]]].reshape(-1, 2)
        near = np.all((obs > lo - 1.0) & (obs < hi + 1.0), axis=1)
        if near.any():
            r = float(np.max(run.obstacle_radius_m[active], initial=0.0))
            lo = np.minimum(lo, obs[near].min(axis=0) - r)
            hi = np.maximum(hi, obs[near].max(axis=0) + r)
    lo, hi = lo - margin_m, hi + margin_m
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


class Scene:
    """The figure and its moving artists for one run; :meth:`draw` renders one tick.

    Args:
        run: The recorded run.
        size_px: Frame width and height in pixels.
        dpi: Dots per inch of the figure (fonts scale with it).
    """

    def __init__(self, run: RunFiles, size_px: tuple[int, int] = (640, 512), dpi: int = 100):
        self.run = run
        self.size_px = size_px
        self.fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.09, 0.08, 0.89, 0.84))
        self._fit_view()
        self._static()
        self._moving()
        self._sonar_index()
        self._track_index()
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self._axes_background = self.canvas.copy_from_bbox(self.ax.bbox)
        self._fresh = True
        """Whether the canvas shows only the background (then the whole of it is restored)."""

    # construction ---------------------------------------------------------------------------

    def _fit_view(self) -> None:
        """Limits with equal scales on both axes, filling the axes box."""
        x0, x1, y0, y1 = _view_limits(self.run, self.run.robot_radius_m + 0.3)
        box = self.ax.get_position()
        w_px, h_px = box.width * self.size_px[0], box.height * self.size_px[1]
        scale = min(w_px / (x1 - x0), h_px / (y1 - y0))
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        hw, hh = w_px / scale / 2, h_px / scale / 2
        self.ax.set_xlim(cx - hw, cx + hw)
        self.ax.set_ylim(cy - hh, cy + hh)
        self.ax.set_aspect("auto")

    def _static(self) -> None:
        ax, run = self.ax, self.run
        path = run.desired_path_m
        ax.plot(path[:, 0], path[:, 1], "--", color=PATH_COLOUR, lw=1.2, zorder=1)
        ax.plot(*path[0], "^", color="k", ms=7, zorder=1)
        ax.plot(*path[-1], "*", color="k", ms=10, zorder=1)
        ax.grid(alpha=0.25)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x [m]", fontsize=8, labelpad=1)
        ax.set_ylabel("y [m]", fontsize=8, labelpad=1)
        handles = [
            Line2D([], [], ls="--", color=PATH_COLOUR, label="desired path"),
            Line2D([], [], color=TRAIL_COLOUR, label="trail"),
            Patch(color=OBSTACLE_COLOUR, alpha=0.6, label="obstacle"),
            Line2D([], [], color=TRACK_COLOUR, marker="o", ms=4, label="track, velocity, 2σ"),
            Patch(color=CONE_ECHO, label="sonar firing"),
            Line2D([], [], ls="", marker="x", color="k", ms=5, label="echo"),
        ]
        self.fig.legend(
            handles=handles, loc="upper center", ncol=6, fontsize=6.5, frameon=False,
            bbox_to_anchor=(0.53, 1.0), handlelength=1.6, columnspacing=1.0,
        )  # fmt: skip

    def _moving(self) -> None:
        ax = self.ax
        self.trail = Line2D([], [], color=TRAIL_COLOUR, lw=1.2, zorder=2)
        # One collection for the world's shapes (obstacles, then cones, then track ellipses, in
        # drawing order) and one for the robot (body, then wheels): few artists, fast frames.
        self.shapes = PolyCollection([], zorder=3)
        self.arrows = LineCollection([], colors=TRACK_COLOUR, lw=1.2, zorder=5)
        self.track_dots = Line2D([], [], ls="", marker="o", ms=3, color=TRACK_COLOUR, zorder=5)
        self.echoes = Line2D([], [], ls="", marker="x", ms=5, mew=1.2, color="k", zorder=6)
        self.robot = PolyCollection([], edgecolors="none", zorder=7)
        self.heading = Line2D([], [], color="k", lw=1.6, zorder=9, solid_capstyle="butt")
        self.artists = [
            self.trail, self.shapes, self.arrows, self.track_dots, self.echoes, self.robot,
            self.heading,
        ]  # fmt: skip
        for artist in self.artists:
            ax.add_artist(artist)
            artist.set_animated(True)
        self._shape_parts: dict[str, tuple[list, list, list, list]] = {}
        # The labels' fixed parts are in the background; the clock and the mode badge are
        # pasted from cached pixels (see mecanav.viz.labels).
        fig = self.fig
        fig.text(0.09, 0.935, self.run.name, fontsize=8, weight="bold", va="center")
        fig.text(0.585, 0.935, "t =", fontsize=8, va="center", ha="right")
        fig.text(0.715, 0.935, "s", fontsize=8, va="center")
        fig.text(0.76, 0.935, "mode:", fontsize=8, va="center")
        w, h = self.size_px
        self.clock = Clock(fig, 0.705 * w, 0.935 * h, 8, 8)
        self.badge = Badge(fig, (0.825, 0.915, 0.155, 0.04), 8)
        robot = self.run.meta["robot"]
        a, b = robot.get("half_wheelbase_m", 0.15), robot.get("half_track_m", 0.15)
        r = robot.get("wheel_radius_m", 0.05)
        w = 0.4 * r
        wheel = np.array([[-r, -w], [r, -w], [r, w], [-r, w]])
        centres = np.array([[a, b], [a, -b], [-a, b], [-a, -b]])  # FL, FR, RL, RR
        self._wheel_body = centres[:, None, :] + wheel[None, :, :]

    def _sonar_index(self) -> None:
        """Per tick and sensor, the latest reading and whether it is recent; echo positions."""
        sonar, meta = self.run.sonar, self.run.meta.get("sonar")
        self._sonar = None
        if sonar is None or meta is None or len(sonar.t_s) == 0:
            return
        n, t = len(meta["mount_angle_rad"]), self.run.t_s
        latest = np.full((len(t), n), -1)
        for s in range(n):
            rows = np.flatnonzero(sonar.sensor == s + 1)
            i = np.searchsorted(sonar.t_s[rows], t + 1e-6, side="right") - 1
            latest[:, s] = np.where(i >= 0, rows[np.maximum(i, 0)], -1)
        recent = (latest >= 0) & (sonar.t_s[latest] > t[:, None] - float(meta["cycle_s"]) - 1e-6)
        # where each echo was, from the pose the robot had when it was heard
        sensor = np.clip(sonar.sensor - 1, 0, n - 1)
        th = sonar.pose[:, 2]
        mount = th + np.asarray(meta["mount_angle_rad"])[sensor]
        axis = th + np.asarray(meta["pointing_angle_rad"])[sensor]
        r0, rng = float(meta["mount_radius_m"]), sonar.range_m
        echo_xy = sonar.pose[:, :2] + np.column_stack(
            [r0 * np.cos(mount) + rng * np.cos(axis), r0 * np.sin(mount) + rng * np.sin(axis)]
        )
        self._sonar = (latest, recent, echo_xy, meta)

    def _track_index(self) -> None:
        """Track rows of each tick: tick k owns rows [start[k], stop[k])."""
        tr = self.run.tracks
        if tr is None:
            self._track_span = None
            return
        t = self.run.t_s
        self._track_span = (
            np.searchsorted(tr.t_s, t - 1e-6, side="left"),
            np.searchsorted(tr.t_s, t + 1e-6, side="right"),
        )

    # per frame ------------------------------------------------------------------------------

    def mode_at(self, k: int) -> str:
        """Planner mode of tick k ("" for runs without modes)."""
        return "" if self.run.mode is None else str(self.run.mode[k])

    def body_colour(self, k: int) -> str:
        """The body colour drawn at tick k."""
        return MODE_COLOURS.get(self.mode_at(k), OTHER_MODE_COLOUR)

    def pixel_of(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world points [m] as (column, row) pixel positions of a frame."""
        disp = self.ax.transData.transform(np.reshape(xy, (-1, 2)))
        col, row = disp[:, 0], self.size_px[1] - disp[:, 1]
        return np.stack([col, row], axis=-1).reshape(np.shape(xy))

    def _update_robot(self, k: int) -> None:
        x, y, th = self.run.pose[k]
        radius = self.run.robot_radius_m
        body = np.array([x, y]) + radius * _CIRCLE
        wheels = self._wheel_body @ _rot(th).T + np.array([x, y])
        self.robot.set_verts([body, *wheels])
        self.robot.set_facecolors([self.body_colour(k), *[WHEEL_COLOUR] * len(wheels)])
        self.heading.set_data([x, x + radius * np.cos(th)], [y, y + radius * np.sin(th)])
        self.trail.set_data(self.run.pose[: k + 1, 0], self.run.pose[: k + 1, 1])

    def _update_obstacles(self, k: int) -> list[np.ndarray]:
        """Outlines of the true obstacles at tick k."""
        obs = self.run.obstacles
        if obs is None:
            return []
        active = self.run.obstacle_active[: obs.shape[1]]
        radius = self.run.obstacle_radius_m[: obs.shape[1]]
        centres = obs[k][active]
        return list(centres[:, None, :] + radius[active, None, None] * _CIRCLE)

    def _update_sonar(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(S, 10, 2) cone outlines and (S, 4) faces at tick k; sets the echo marks."""
        if self._sonar is None:
            return np.zeros((0, 10, 2)), np.zeros((0, 4))
        latest, recent, echo_xy, meta = self._sonar
        rows, fired = latest[k], recent[k]
        rng = self.run.sonar.range_m[rows]
        echo = fired & np.isfinite(rng)
        rmax = float(meta["range_max_m"])
        length = np.where(echo, rng, np.where(fired, rmax, min(IDLE_CONE_LENGTH_M, rmax)))
        faces = np.where(echo[:, None], CONE_ECHO, np.where(fired[:, None], CONE_SILENT, CONE_IDLE))
        x, y, th = self.run.pose[k]
        mount = th + np.asarray(meta["mount_angle_rad"])
        axis = th + np.asarray(meta["pointing_angle_rad"])
        r0 = float(meta["mount_radius_m"])
        apex = np.column_stack([x + r0 * np.cos(mount), y + r0 * np.sin(mount)])
        ang = axis[:, None] + 0.5 * float(meta["fov_rad"]) * _ARC[None, :]
        arc = apex[:, None, :] + length[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
        pts = echo_xy[rows[echo]]
        self.echoes.set_data(pts[:, 0], pts[:, 1])
        return np.concatenate([apex[:, None, :], arc], axis=1), faces

    def _update_tracks(self, k: int) -> list[np.ndarray]:
        """Covariance ellipses of the tracks at tick k; sets their dots and arrows."""
        if self._track_span is None:
            return []
        tr = self.run.tracks
        rows = slice(int(self._track_span[0][k]), int(self._track_span[1][k]))
        pos, vel, cov = tr.position_m[rows], tr.velocity_m_s[rows], tr.cov_m2[rows]
        self.track_dots.set_data(pos[:, 0], pos[:, 1])
        ok = np.all(np.isfinite(cov), axis=1)
        mats = np.stack([cov[ok, 0], cov[ok, 1], cov[ok, 1], cov[ok, 2]], axis=1).reshape(-1, 2, 2)
        lam, vec = np.linalg.eigh(mats)
        axes = vec * (ELLIPSE_SIGMA * np.sqrt(np.clip(lam, 0.0, None)))[:, None, :]
        self.arrows.set_segments(_arrows(pos, vel * ARROW_HORIZON_S))
        return list(pos[ok, None, :] + _CIRCLE[None] @ np.transpose(axes, (0, 2, 1)))

    def _update_shapes(self, k: int) -> None:
        """Obstacles, then sonar cones, then track ellipses, into the one shape collection."""
        obstacles = self._update_obstacles(k)
        cones, cone_faces = self._update_sonar(k)
        ellipses = self._update_tracks(k)
        n_o, n_c, n_e = len(obstacles), len(cones), len(ellipses)
        self.shapes.set_verts([*obstacles, *cones, *ellipses])  # list: outlines differ in length
        self.shapes.set_facecolors(
            [*[OBSTACLE_FACE] * n_o, *map(tuple, cone_faces), *[ELLIPSE_FACE] * n_e] or ["none"]
        )
        self.shapes.set_edgecolors(
            [*[OBSTACLE_EDGE] * n_o, *[CONE_EDGE] * n_c, *[TRACK_COLOUR] * n_e] or ["none"]
        )
        self.shapes.set_linewidths([*[0.8] * n_o, *[0.5] * n_c, *[0.8] * n_e] or [0.0])

    def draw(self, k: int, t_s: float | None = None) -> np.ndarray:
        """Render tick k, labelled with time ``t_s`` (default the tick's).

        Returns:
            (H, W, 4) uint8 RGBA pixels: a view of the canvas, valid until the next draw.
        """
        t_s = float(self.run.t_s[k]) if t_s is None else t_s
        self._update_robot(k)
        self._update_shapes(k)
        if self._fresh:  # the labels then change only where they differ from the last frame
            self.canvas.restore_region(self._background)
            self._fresh = False
        else:
            self.canvas.restore_region(self._axes_background)
        self.clock.draw(f"{t_s:.2f}")
        self.badge.draw(self.mode_at(k) or "—", self.body_colour(k))
        for artist in self.artists:
            self.ax.draw_artist(artist)
        w, h = self.size_px
        return np.frombuffer(self.canvas.buffer_rgba(), dtype=np.uint8).reshape(h, w, 4)


def _arrows(origin: np.ndarray, delta: np.ndarray) -> list[np.ndarray]:
    """Shaft and two barbs of each arrow from ``origin`` along ``delta`` (zero ones skipped)."""
    length = np.hypot(delta[:, 0], delta[:, 1])
    keep = length > 1e-3
    origin, delta, length = origin[keep], delta[keep], length[keep]
    tip = origin + delta
    head = np.minimum(0.3 * length, 0.08)[:, None]
    unit = delta / length[:, None]
    segs = []
    for sign in (1.0, -1.0):
        c, s = np.cos(np.pi - 0.45), sign * np.sin(np.pi - 0.45)
        barb = np.column_stack([c * unit[:, 0] - s * unit[:, 1], s * unit[:, 0] + c * unit[:, 1]])
        segs.append(np.stack([tip, tip + head * barb], axis=1))
    shafts = np.stack([origin, tip], axis=1)
    return list(np.concatenate([shafts, *segs])) if len(origin) else []
