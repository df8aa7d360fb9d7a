"""Synthetic sonar readings for the tracker tests, and a loop that feeds them to a tracker.

Readings are synthesized here from true obstacle positions with a brute-force cone model
(points sampled on the obstacle discs), independent of the sonar simulator and of the
trackers' own cone geometry.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mecanav.perception import PerceptionConfig, Tracker, Tracks, make_tracker
from mecanav.perception.base import TrackerInput
from mecanav.sensing import Readings, SonarLayout, WorldSnapshot

METHODS = ("kalman", "two_point")
"""The trackers of sonar echoes."""
FOV = math.radians(15.0)
R_OB = 0.15
DT = 0.02

LAYOUT = SonarLayout.from_degrees([(10, 0), (-10, 0), (45, 45), (-45, -45), (90, 90), (-90, -90)])
"""The paper's six sensors on a 0.25 m body radius."""


def sensor_world_poses(pose: np.ndarray) -> np.ndarray:
    """(N, S, 3) sensor (x, y, heading), written out directly for the tests."""
    th = pose[:, 2:3]
    mount = th + np.asarray(LAYOUT.mount_angle_rad)
    x = pose[:, 0:1] + LAYOUT.mount_radius_m * np.cos(mount)
    y = pose[:, 1:2] + LAYOUT.mount_radius_m * np.sin(mount)
    return np.stack([x, y, th + np.asarray(LAYOUT.pointing_angle_rad)], axis=-1)


_ANGLES = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
_DISC = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=-1)
"""Unit-circle samples: the nearest point of a disc to an outside apex is on its boundary."""


def synthetic_ranges(pose: np.ndarray, centres: np.ndarray, noise: float = 0.0, rng=None):
    """(N, S) ranges: nearest sampled point of any disc (radius R_OB) inside each cone."""
    sp = sensor_world_poses(pose)
    pts = centres[:, :, None, :] + R_OB * _DISC[None, None]  # (N, K, M, 2)
    rel = pts[:, None] - sp[:, :, None, None, :2]  # (N, S, K, M, 2)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    bearing = np.arctan2(rel[..., 1], rel[..., 0]) - sp[:, :, None, None, 2]
    bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
    dist = np.where(np.abs(bearing) <= FOV / 2, dist, np.inf)
    r = dist.min(axis=(2, 3))
    if noise > 0:
        r = r + noise * rng.standard_normal(r.shape)
    return np.where(np.isfinite(r) & (r <= 4.0), r, np.nan)


def tracker_input(
    t: float,
    ranges: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    path_dir: np.ndarray,
    centres: np.ndarray | None = None,
) -> TrackerInput:
    """The input of one update: ranges (N, S) where ``fired`` ((S,) or (N, S)), read at the
    (true and estimated) pose; the world snapshot holds ``centres`` (N, K, 2) at rest, or no
    obstacle."""
    n = ranges.shape[0]
    mask = np.broadcast_to(np.asarray(fired, dtype=bool), ranges.shape)
    if centres is None:
        centres = np.zeros((n, 0, 2))
    k = centres.shape[1]
    world = WorldSnapshot(
        t, centres, np.zeros_like(centres), np.full((n, k), R_OB), np.ones((n, k), dtype=bool)
    )
    return TrackerInput(t, Readings(ranges, mask, LAYOUT), world, pose, pose, path_dir)


def update(
    tracker: Tracker,
    state,
    t: float,
    ranges: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    path_dir: np.ndarray,
):
    """``tracker.update`` with the input of :func:`tracker_input`."""
    return tracker.update(state, tracker_input(t, ranges, fired, pose, path_dir))


def run(
    method: str,
    centres_fn: Callable[[float], np.ndarray],
    n_ticks: int,
    pose_fn=None,
    path_dir=None,
    cfg: PerceptionConfig | None = None,
    noise: float = 0.003,
    seed: int = 0,
) -> tuple[Tracks, list[Tracks]]:
    """Feed synthetic readings of all six sensors every 3rd tick; return the final tracks."""
    first = centres_fn(0.0)
    n = first.shape[0]
    pose_fn = pose_fn or (lambda t: np.zeros((n, 3)))
    path_dir = np.tile([1.0, 0.0], (n, 1)) if path_dir is None else path_dir
    cfg = PerceptionConfig(method=method) if cfg is None else cfg
    tracker = make_tracker(cfg)
    state = tracker.init(n)
    rng = np.random.default_rng(seed)
    history = []
    for k in range(n_ticks):
        t = k * DT
        fire = k % 3 == 0
        pose = pose_fn(t)
        ranges = (
            synthetic_ranges(pose, centres_fn(t), noise, rng) if fire else np.full((n, 6), np.nan)
        )
        state = update(tracker, state, t, ranges, np.full(6, fire), pose, path_dir)
        history.append(tracker.tracks(state))
    return history[-1], history


def nearest(tracks: Tracks, world: int, point) -> int:
    """Slot of the valid track of ``world`` nearest ``point``."""
    gap = np.linalg.norm(tracks.position_m[world] - np.asarray(point), axis=-1)
    return int(np.nanargmin(np.where(tracks.valid[world], gap, np.inf)))
