"""The shape every velocity-choosing avoidance method shares: targets, neighbours, a velocity.

A method such as ORCA, VO or potential fields decides each tick one world-frame velocity per
world from the path's preferred velocity and the neighbouring obstacles; :mod:`command` turns
that into the reference the controller tracks. :class:`VelocityPlanner` holds that tick, so
a method is its options, its context and :meth:`VelocityPlanner.velocity`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mecanav.planning.avoidance.base import PlannerContext, PlannerInput, PlannerOutput
from mecanav.planning.avoidance.command import (
    CommandState,
    PathTargets,
    advance,
    init_state,
    path_targets,
)
from mecanav.planning.avoidance.neighbours import Neighbours, neighbours


class VelocityPlanner:
    """Base of the methods that pick a velocity per world (pure functions of a CommandState)."""

    def __init__(self, options: Any, context: PlannerContext) -> None:
        self.o, self.ctx = options, context

    def init(self, n_worlds: int) -> CommandState:
        """All worlds tracking at the start of the path."""
        return init_state(self.ctx.reference, n_worlds)

    def velocity(
        self, inp: PlannerInput, targets: PathTargets, obstacles: Neighbours
    ) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) chosen world velocities [m/s] and (N,) bool, the worlds avoiding."""
        raise NotImplementedError

    def plan(self, state: CommandState, inp: PlannerInput) -> tuple[CommandState, PlannerOutput]:
        """One tick: the path's targets, the neighbours, the method's velocity; the reference."""
        targets = path_targets(self.ctx.reference, state, self.o)
        v, engaged = self.velocity(inp, targets, neighbours(inp, self.ctx, self.o))
        return advance(
            self.ctx.reference, state, targets, v, engaged, inp.pose, self.o,
            self.ctx.control_period_s,
        )  # fmt: skip
