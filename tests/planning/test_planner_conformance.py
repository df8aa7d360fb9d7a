"""Every registered avoidance method passes the conformance checks, and the checks catch the
faults they are written for."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

import mecanav.planning.avoidance  # noqa: F401  (registers the built-in methods)
from mecanav.planning.avoidance.base import (
    PLANNERS,
    NoOptions,
    PlannerContext,
    PlannerInput,
    PlannerOutput,
    available_planners,
)
from mecanav.planning.avoidance.checks import PlannerCheckError, check_planner
from mecanav.types import Reference


@pytest.mark.parametrize("name", available_planners())
def test_registered_planner_passes_the_checks(name: str) -> None:
    check_planner(name)


@dataclass(frozen=True)
class _Follow:
    """Follows the path reference; each fault variant breaks one rule."""

    fault: str
    ctx: PlannerContext

    def init(self, n_worlds: int) -> dict:
        return {"progress": np.zeros(n_worlds)}

    def plan(self, state: dict, inp: PlannerInput) -> tuple[dict, PlannerOutput]:
        n = inp.pose.shape[0]
        progress = state["progress"]
        if self.fault == "in_place":
            progress += self.ctx.control_period_s
        else:
            progress = progress + self.ctx.control_period_s
        base = self.ctx.reference.sample(progress)
        pose = base.pose
        if self.fault == "mixes_worlds":
            pose = pose + np.mean(inp.pose, axis=0) * 1e-3
        mode = np.zeros(n, dtype=np.int8 if self.fault != "wrong_dtype" else np.int64)
        out = PlannerOutput(Reference(pose, base.velocity, base.acceleration), inp.base_dir, mode)
        return {"progress": progress}, out


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("in_place", "writes into its state or input"),
        ("mixes_worlds", "alone differs"),
        ("wrong_dtype", "mode must be"),
    ],
)
def test_the_checks_catch_a_faulty_planner(fault: str, message: str) -> None:
    name = f"_faulty_{fault}"
    PLANNERS.register(name, NoOptions)(lambda options, ctx: _Follow(fault, ctx))
    try:
        with pytest.raises(PlannerCheckError, match=message):
            check_planner(name)
    finally:
        PLANNERS.unregister(name)


def test_the_checks_catch_hidden_state() -> None:
    @dataclass
    class Counting:
        ctx: PlannerContext
        calls: int = 0

        def init(self, n_worlds: int) -> None:
            return None

        def plan(self, state: None, inp: PlannerInput) -> tuple[None, PlannerOutput]:
            self.calls += 1
            base = replace(inp.base, pose=inp.base.pose + 1e-6 * self.calls)
            return None, PlannerOutput(base, inp.base_dir, np.zeros(len(inp.pose), np.int8))

    PLANNERS.register("_faulty_counting", NoOptions)(lambda options, ctx: Counting(ctx))
    try:
        with pytest.raises(PlannerCheckError, match="same state and input"):
            check_planner("_faulty_counting")
    finally:
        PLANNERS.unregister("_faulty_counting")
