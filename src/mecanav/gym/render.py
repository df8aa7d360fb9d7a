"""The picture of an environment's episode: the animation's scene, drawn from the ticks so far."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mecanav.gym.core import Worlds
from mecanav.viz.run_files import RunFiles
from mecanav.viz.scene import Scene


class EpisodeTrace:
    """World 0's ticks of the current episode, kept for rendering."""

    def __init__(self, worlds: Worlds) -> None:
        st = worlds.stepper
        ref = st.batch.reference
        self.period = worlds.template.simulation.control_period_s
        self.path = ref.sample(np.linspace(0.0, ref.duration_s, 200)).pose[:, :2]
        self.robot_radius = worlds.params.radius_m
        self.field = st.field
        self.t: list[float] = []
        self.state: list[np.ndarray] = []
        self.ref: list[np.ndarray] = []
        self.obstacles: list[np.ndarray] = []
        self.add(worlds)

    def add(self, worlds: Worlds) -> None:
        """Keep world 0's current tick."""
        st = worlds.stepper
        self.t.append(float(st.tick[0] * self.period))
        self.state.append(st.state[0].copy())
        self.ref.append(np.append(st.command.point_m[0], st.command.heading_rad[0]))
        self.obstacles.append(worlds.sensed.centres_m[0].copy())

    def frame(self, size_px: tuple[int, int] = (640, 512)) -> np.ndarray:
        """(H, W, 3) uint8 picture of the last tick."""
        state = np.array(self.state)
        k = max(len(o) for o in self.obstacles)
        obstacles = np.full((len(self.obstacles), k, 2), np.nan)
        for i, o in enumerate(self.obstacles):
            obstacles[i, : len(o)] = o
        field = self.field
        meta = {
            "robot": {"radius_m": self.robot_radius},
            "desired_path_m": self.path.tolist(),
            "waypoints_m": self.path.tolist(),
            "obstacles": {
                "radius_m": [] if field is None else field.radius_m[0].tolist(),
                "active": [] if field is None else field.active[0].tolist(),
            },
        }
        run = RunFiles(
            folder=Path("."), t_s=np.array(self.t), pose=state[:, :3], velocity=state[:, 3:],
            ref_pose=np.array(self.ref), pose_est=None, mode=None,
            obstacles=obstacles if k else None, sonar=None, tracks=None, summary={"name": "env"},
            meta=meta,
        )  # fmt: skip
        image = Scene(run, size_px).draw(len(self.t) - 1)
        return np.ascontiguousarray(image[..., :3])
