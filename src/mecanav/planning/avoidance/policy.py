"""A learned (or scripted) policy as an avoidance method: observation in, velocity command out.

The policy sees what the Gymnasium environment :mod:`mecanav.gym` gives it (built by
:func:`observation` here, so that a policy trained there acts the same way in a benchmark):

* ``sonar_m`` (S,): each sonar's latest range [m], the sonar's maximum range when it heard no
  echo; ``sonar_valid`` (S,): 1 where the latest reading was an echo;
* ``goal_m`` (2,) and ``carrot_m`` (2,): the goal and the path's carrot (the point of the path
  ``lookahead_m`` ahead of the progress point) in the body frame [m];
* ``twist`` (3,): the body-frame velocity vx, vy [m/s] and the yaw rate [rad/s];
* optionally ``obstacles`` (K, 5) with ``obstacles_mask`` (K,): the K nearest obstacles'
  relative position and velocity in the body frame [m, m/s] and radius [m], nearest first.

It returns a body-frame velocity command (vx, vy [m/s], yaw rate [rad/s]) for every world,
clipped to ``max_speed_m_s`` per axis and ``max_yaw_rate_rad_s``; the command follows the path
through the shared layer of :mod:`mecanav.planning.avoidance.command`, always engaged.

``[avoidance] method = "policy"`` loads the policy named by ``path``: a Python entry point
``"package.module:callable"``, a TorchScript file (``.pt``, needs torch) or an ONNX file
(``.onnx``, needs onnxruntime). The callable takes the observation as a dict of float32 arrays
with a leading world axis and returns (N, 3) actions.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mecanav.planning.avoidance.base import (
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    register_planner,
)
from mecanav.planning.avoidance.command import (
    CommandOptions,
    CommandState,
    advance,
    init_state,
    path_targets,
)

POSITION_LIMIT_M = 1000.0
"""Relative positions in an observation are clipped to +-this [m]."""
SPEED_LIMIT = 100.0
"""Velocities and the yaw rate in an observation are clipped to +-this [m/s, rad/s]."""

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]
"""Observations (a dict of (N, ...) float32 arrays) -> (N, 3) body-frame commands."""


@dataclass(frozen=True)
class PolicyOptions(CommandOptions):
    """Options of ``policy`` (``[avoidance]`` table) and the action limits of the environment."""

    path: str = "mecanav.planning.avoidance.policy:pursue_carrot"
    """The policy: ``module:callable``, a TorchScript ``.pt`` or an ONNX ``.onnx`` file
    (default: the scripted :func:`pursue_carrot`)."""
    max_yaw_rate_rad_s: float = 1.0
    """Largest yaw rate a command may ask for [rad/s]."""

    def __post_init__(self) -> None:
        CommandOptions.__post_init__(self)
        if not self.max_yaw_rate_rad_s > 0:
            raise ValueError(f"max_yaw_rate_rad_s: must be > 0 (got {self.max_yaw_rate_rad_s})")
        probe_policy(load_policy(self.path), self.path)  # bad input, found early


def body_to_world(action: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """(N, 2) world velocities of body-frame commands (N, >=2) at headings (N,) [m/s]."""
    a = np.asarray(action, dtype=float)
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]])


def world_to_body(vectors: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """(N, ..., 2) world-frame vectors turned into the body frames at headings (N,)."""
    v = np.asarray(vectors, dtype=float)
    shape = (len(heading_rad),) + (1,) * (v.ndim - 2)
    c, s = np.cos(heading_rad).reshape(shape), np.sin(heading_rad).reshape(shape)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


def action_limits(options: PolicyOptions) -> np.ndarray:
    """(3,) largest |vx|, |vy| [m/s] and |yaw rate| [rad/s] of a command."""
    return np.array([options.max_speed_m_s, options.max_speed_m_s, options.max_yaw_rate_rad_s])


def clip_action(action: np.ndarray, options: PolicyOptions) -> np.ndarray:
    """(N, 3) commands clipped to the limits (NaN becomes 0)."""
    limit = action_limits(options)
    a = np.nan_to_num(np.asarray(action, dtype=float).reshape(-1, 3))
    return np.clip(a, -limit, limit)


@dataclass(frozen=True)
class ObstacleTable:
    """True or tracked obstacles of N worlds, K slots each (world frame)."""

    centres_m: np.ndarray
    """(N, K, 2) [m], NaN in empty slots."""
    velocities_m_s: np.ndarray
    """(N, K, 2) [m/s]."""
    radii_m: np.ndarray
    """(N, K) [m]."""
    active: np.ndarray
    """(N, K) bool."""


def observation(
    ranges_m: np.ndarray,
    range_max_m: float,
    pose: np.ndarray,
    velocity: np.ndarray,
    goal_m: np.ndarray,
    carrot_m: np.ndarray,
    table: ObstacleTable | None = None,
    slots: int = 0,
) -> dict[str, np.ndarray]:
    """The policy's observation of N worlds (see the module docstring), float32 arrays.

    Args:
        ranges_m: (N, S) latest sonar ranges [m], NaN for no echo.
        range_max_m: What a silent sonar reports [m].
        pose: (N, 3) robot pose [m, m, rad].
        velocity: (N, 3) world-frame velocity [m/s, m/s, rad/s].
        goal_m: (2,) goal [m].
        carrot_m: (N, 2) carrot [m].
        table: Obstacles for the ``obstacles`` entries (None: no such entries).
        slots: K, the number of table rows (nearest obstacles first).
    """
    theta = pose[:, 2]
    echo = np.isfinite(ranges_m)
    obs = {
        "sonar_m": np.where(echo, ranges_m, range_max_m),
        "sonar_valid": echo.astype(np.int8),
        "goal_m": world_to_body(np.asarray(goal_m)[None, :] - pose[:, :2], theta),
        "carrot_m": world_to_body(carrot_m - pose[:, :2], theta),
        "twist": np.column_stack([world_to_body(velocity[:, :2], theta), velocity[:, 2]]),
    }
    obs["goal_m"] = np.clip(obs["goal_m"], -POSITION_LIMIT_M, POSITION_LIMIT_M)
    obs["carrot_m"] = np.clip(obs["carrot_m"], -POSITION_LIMIT_M, POSITION_LIMIT_M)
    obs["twist"] = np.clip(obs["twist"], -SPEED_LIMIT, SPEED_LIMIT)
    if table is not None:
        rows, obs["obstacles_mask"] = _table(table, pose, velocity, slots)
        rows[..., :2] = np.clip(rows[..., :2], -POSITION_LIMIT_M, POSITION_LIMIT_M)
        rows[..., 2:4] = np.clip(rows[..., 2:4], -SPEED_LIMIT, SPEED_LIMIT)
        rows[..., 4] = np.clip(rows[..., 4], 0.0, POSITION_LIMIT_M)
        obs["obstacles"] = rows
    return {
        k: v.astype(np.int8 if k.endswith(("valid", "mask")) else np.float32)
        for k, v in obs.items()
    }


def _table(
    table: ObstacleTable, pose: np.ndarray, velocity: np.ndarray, slots: int
) -> tuple[np.ndarray, np.ndarray]:
    """(N, slots, 5) nearest obstacles in the body frame and their (N, slots) mask."""
    n = len(pose)
    rel = table.centres_m - pose[:, None, :2]
    dist = np.where(table.active, np.hypot(rel[..., 0], rel[..., 1]), np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :slots]
    take = min(slots, order.shape[1])
    rows = np.arange(n)[:, None]
    idx = order[:, :take]
    out = np.zeros((n, slots, 5))
    mask = np.zeros((n, slots), dtype=bool)
    mask[:, :take] = table.active[rows, idx]
    theta = pose[:, 2]
    out[:, :take, :2] = world_to_body(rel[rows, idx], theta)
    out[:, :take, 2:4] = world_to_body(
        table.velocities_m_s[rows, idx] - velocity[:, None, :2], theta
    )
    out[:, :take, 4] = np.broadcast_to(table.radii_m, table.active.shape)[rows, idx]
    out[~mask] = 0.0
    return out, mask


def pursue_carrot(obs: dict[str, np.ndarray]) -> np.ndarray:
    """A scripted policy: head for the carrot at up to 0.3 m/s, no yaw, no avoidance.

    The baseline a learned policy has to beat, and the policy the tests script
    (``path = "mecanav.planning.avoidance.policy:pursue_carrot"``).
    """
    carrot = np.asarray(obs["carrot_m"], dtype=float)
    dist = np.hypot(carrot[:, 0], carrot[:, 1])
    scale = np.minimum(0.3, dist) / np.where(dist > 0, dist, 1.0)
    return np.column_stack([carrot * scale[:, None], np.zeros(len(carrot))])


def load_policy(path: str) -> Policy:
    """The policy named by ``path`` (see the module docstring).

    Raises:
        ValueError: if it cannot be loaded (missing module, file or library).
    """
    if not path:
        raise ValueError("path: the policy method needs path = 'module:callable' or a file")
    suffix = Path(path).suffix.lower()
    if suffix in (".pt", ".ts", ".onnx"):
        if not Path(path).is_file():
            raise ValueError(f"path: no such file {path!r}")
        return _onnx(path) if suffix == ".onnx" else _torchscript(path)
    module_name, _, attr = path.partition(":")
    if not attr:
        raise ValueError(f"path: expected 'module:callable' (got {path!r})")
    try:
        target = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"path: cannot load {path!r} ({exc})") from None
    if not callable(target):
        raise ValueError(f"path: {path!r} is not callable")
    return target


def probe_policy(policy: Policy, path: str) -> None:
    """Call ``policy`` once on a one-world observation (six silent sonars, at rest, the goal
    ahead) and check that it answers with one finite (vx, vy, omega) command.

    Raises:
        ValueError: naming the policy, when it fails or answers with anything else.
    """
    obs = observation(
        np.full((1, 6), np.nan), 4.0, np.zeros((1, 3)), np.zeros((1, 3)), np.array([1.0, 0.0]),
        np.array([[0.5, 0.0]]),
    )  # fmt: skip
    try:
        action = np.asarray(policy(obs), dtype=float)
    except Exception as exc:  # any failure of user code is that policy's
        raise ValueError(
            f"path: the policy {path!r} failed on a one-world observation "
            f"({type(exc).__name__}: {exc})"
        ) from None
    if action.shape != (1, 3):
        raise ValueError(
            f"path: the policy {path!r} must return one (vx, vy, omega) row per world "
            f"(got shape {action.shape} for one world)"
        )
    if not np.isfinite(action).all():
        raise ValueError(f"path: the policy {path!r} returned a non-finite command {action[0]}")


def _torchscript(path: str) -> Policy:
    try:
        import torch
    except ImportError:
        raise ValueError("path: a TorchScript policy needs torch installed") from None
    module = torch.jit.load(path)

    def run(obs: dict[str, np.ndarray]) -> np.ndarray:
        with torch.no_grad():
            out = module({k: torch.from_numpy(np.asarray(v, np.float32)) for k, v in obs.items()})
        return out.numpy()

    return run


def _onnx(path: str) -> Policy:
    try:
        import onnxruntime
    except ImportError:
        raise ValueError("path: an ONNX policy needs onnxruntime installed") from None
    session = onnxruntime.InferenceSession(path)
    names = [i.name for i in session.get_inputs()]

    def run(obs: dict[str, np.ndarray]) -> np.ndarray:
        if all(name in obs for name in names):
            feed = {name: np.asarray(obs[name], np.float32) for name in names}
        else:  # one input: the entries flattened and concatenated in key order
            flat = [
                np.asarray(obs[k], np.float32).reshape(len(obs["twist"]), -1) for k in sorted(obs)
            ]
            feed = {names[0]: np.concatenate(flat, axis=1)}
        return session.run(None, feed)[0]

    return run


class PolicyPlanner:
    """A policy over N worlds, behind the Planner interface."""

    def __init__(self, options: PolicyOptions, context: PlannerContext, policy: Policy) -> None:
        self.o, self.ctx, self.policy = options, context, policy
        self.range_max_m = context.sonar_range_max_m or 0.0

    def init(self, n_worlds: int) -> CommandState:
        """All worlds at the start of the path."""
        return init_state(self.ctx.reference, n_worlds)

    def plan(self, state: CommandState, inp: PlannerInput) -> tuple[CommandState, PlannerOutput]:
        """One tick: observation, the policy's command, the reference."""
        targets = path_targets(self.ctx.reference, state, self.o)
        n = len(inp.pose)
        ranges = inp.ranges if inp.ranges is not None else np.full((n, 0), np.nan)
        obs = observation(
            ranges, self.range_max_m, inp.pose, inp.velocity, self.ctx.reference.goal_m,
            targets.carrot_m,
        )  # fmt: skip
        action = clip_action(self.policy(obs), self.o)
        v_world = body_to_world(action, inp.pose[:, 2])
        return advance(
            self.ctx.reference, state, targets, v_world, np.ones(n, dtype=bool), inp.pose,
            self.o, self.ctx.control_period_s, yaw_rate=action[:, 2],
        )  # fmt: skip


@register_planner("policy", PolicyOptions)
def _policy(options: PolicyOptions, context: PlannerContext) -> PolicyPlanner:
    return PolicyPlanner(options, context, load_policy(options.path))
