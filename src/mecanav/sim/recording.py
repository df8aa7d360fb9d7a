"""A recorded batch run: every control tick of every world, as arrays with a time axis first."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Recording:
    """Channels of shape (T, N, ...) sampled at every control tick, plus per-world facts.

    Standard channels: ``state`` (T, N, 6) x, y, theta, xdot, ydot, thetadot (world frame);
    ``ref`` (T, N, 3) desired pose; ``wheel_speed`` (T, N, 4) [rad/s]; ``torque`` (T, N, 4)
    [N m], the torque applied from that tick on; ``obstacles`` (T, N, K, 2) centres [m].
    """

    t: np.ndarray
    """Tick times (T,) [s]."""
    channels: dict[str, np.ndarray]
    reached_goal: np.ndarray
    """(N,) bool: the world came within the goal tolerance."""
    arrival_index: np.ndarray
    """(N,) index of the tick of arrival (T - 1 when the goal was not reached)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Run facts: reference path, radii, dt, steps, wall time, ..."""

    @property
    def n_worlds(self) -> int:
        """Number of worlds N."""
        return int(self.reached_goal.shape[0])

    def world(self, i: int) -> Recording:
        """World i alone, as a recording with N = 1, cut at its arrival."""
        end = int(self.arrival_index[i]) + 1
        chans = {k: v[:end, i : i + 1] for k, v in self.channels.items()}
        meta = {
            k: (v[i : i + 1] if _per_world(v, self.n_worlds) else v) for k, v in self.meta.items()
        }
        return Recording(
            t=self.t[:end],
            channels=chans,
            reached_goal=self.reached_goal[i : i + 1],
            arrival_index=np.array([end - 1]),
            meta=meta,
        )


def _per_world(value: Any, n: int) -> bool:
    """Whether a meta value holds one entry per world (an array or list of length N)."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1 and value.shape[0] == n and n > 1
    return isinstance(value, list) and len(value) == n and n > 1


class Recorder:
    """Collects per-tick arrays; ``finish`` stacks them into a :class:`Recording`."""

    def __init__(self) -> None:
        self._t: list[float] = []
        self._rows: dict[str, list[np.ndarray]] = {}

    @property
    def n_ticks(self) -> int:
        """Ticks recorded so far."""
        return len(self._t)

    def add(self, t: float, **arrays: np.ndarray) -> None:
        """Append one tick of every channel (arrays with a leading world axis)."""
        self._t.append(t)
        for key, value in arrays.items():
            self._rows.setdefault(key, []).append(value)

    def finish(self, reached: np.ndarray, arrival: np.ndarray, meta: dict[str, Any]) -> Recording:
        """Stack the collected ticks (``np.array`` of the list: what ``np.stack`` gives, at a
        third of its time for hundreds of small arrays; arrays of unequal shapes raise)."""
        chans = {k: _stack(v) for k, v in self._rows.items()}
        return Recording(np.asarray(self._t), chans, reached, arrival, meta)


def _stack(rows: list[np.ndarray]) -> np.ndarray:
    """``np.stack(rows)`` for arrays of one shape and dtype, by ``np.array``."""
    out = np.array(rows)
    if out.dtype == object or out.shape[1:] != np.shape(rows[0]):
        return np.stack(rows)  # (the error, or whatever np.stack makes of such rows)
    return out
