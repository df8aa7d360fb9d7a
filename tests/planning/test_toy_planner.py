"""A new avoidance method is one file with ``@register_planner``: this one registers a toy
method here and shows that it runs from a scenario (a dict and a TOML file), reads its options
from ``[avoidance]`` like any other method, and passes the conformance checks."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from mecanav.planning.avoidance import PlannerContext, PlannerInput, PlannerOutput, register_planner
from mecanav.planning.avoidance.base import available_planners, path_direction
from mecanav.planning.avoidance.checks import check_planner
from mecanav.runner import run_scenario, simulate
from mecanav.scenario.config import load_scenario, scenario_from_dict
from mecanav.scenario.validate import ConfigError
from mecanav.types import STOPPED, TRACKING, Reference


@dataclass(frozen=True)
class StopNearOptions:
    """Options of the toy method."""

    stop_distance_m: float = 0.7
    """Centre distance to a track within which the robot waits [m]."""


@dataclass(frozen=True)
class StopNear:
    """Follow the path, but wait (the reference holds its progress) while a track is near."""

    options: StopNearOptions
    ctx: PlannerContext

    def init(self, n_worlds: int) -> np.ndarray:
        return np.zeros(n_worlds)

    def plan(self, progress: np.ndarray, inp: PlannerInput) -> tuple[np.ndarray, PlannerOutput]:
        near = np.zeros(len(progress), dtype=bool)
        if inp.tracks is not None:
            d = np.linalg.norm(inp.tracks.position_m - inp.pose[:, None, :2], axis=2)
            near = np.any(inp.tracks.valid & (d < self.options.stop_distance_m), axis=1)
        rate = np.where(near, 0.0, 1.0)
        base = self.ctx.reference.sample(progress)
        ref = Reference(base.pose, base.velocity * rate[:, None], base.acceleration * rate[:, None])
        mode = np.where(near, STOPPED, TRACKING).astype(np.int8)
        direction = path_direction(base.velocity[:, :2], base.pose[:, 2])
        return progress + rate * self.ctx.control_period_s, PlannerOutput(
            ref, direction, mode, progress_s=progress
        )


@register_planner("toy_stop_near", StopNearOptions)
def _toy(options: StopNearOptions, context: PlannerContext) -> StopNear:
    return StopNear(options, context)


SCENARIO = {
    "name": "toy",
    "simulation": {"duration_s": 12.0},
    "path": {"shape": "polyline", "points_m": [[0, 0], [3, 0]], "speed_m_s": 0.28},
    "avoidance": {"method": "toy_stop_near", "stop_distance_m": 0.8},
    "obstacles": [{"radius_m": 0.15, "position_m": [1.6, 0.0]}],
}


def test_the_toy_method_is_registered_and_passes_the_checks() -> None:
    assert "toy_stop_near" in available_planners()
    check_planner("toy_stop_near")
    check_planner("toy_stop_near", {"stop_distance_m": 0.3})


def test_the_toy_method_runs_from_a_scenario_dict() -> None:
    sc = scenario_from_dict(SCENARIO)
    assert sc.avoidance.options == StopNearOptions(stop_distance_m=0.8)
    rec = simulate(sc)
    mode = rec.channels["mode"][:, 0]
    assert np.any(mode == STOPPED)  # it waits in front of the obstacle
    gap = np.hypot(*(rec.channels["state"][:, 0, :2] - [1.6, 0.0]).T)
    assert gap.min() > 0.65 and not rec.reached_goal[0]


def test_the_toy_method_runs_from_a_scenario_file(tmp_path: Path) -> None:
    path = tmp_path / "toy.toml"
    path.write_text(
        'name = "toy_file"\n[simulation]\nduration_s = 6.0\n'
        '[path]\nshape = "polyline"\npoints_m = [[0, 0], [1.2, 0]]\nspeed_m_s = 0.28\n'
        '[avoidance]\nmethod = "toy_stop_near"\nstop_distance_m = 0.5\n'
    )
    result = run_scenario(load_scenario(path), tmp_path / "out", twin=False)
    assert result.summary["reached_goal"]
    assert (tmp_path / "out" / "summary.json").exists()


def test_a_misspelt_option_of_the_toy_method_suggests_the_right_one() -> None:
    bad = {**SCENARIO, "avoidance": {"method": "toy_stop_near", "stop_distanc_m": 0.8}}
    with pytest.raises(ConfigError, match="did you mean 'stop_distance_m'"):
        scenario_from_dict(bad)
