"""Planners and inputs shared by the priority-avoidance tests."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from mecanav.model.params import RobotParams
from mecanav.perception.base import Tracks
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput, make_planner
from mecanav.planning.avoidance.checks import check_problem
from mecanav.planning.avoidance.priority import PriorityPlanner
from mecanav.planning.reference import TimedPolyline
from mecanav.sensing.sonar import SonarLayout


def straight_planner(method: str = "priority", **options: object) -> PriorityPlanner:
    """A planner on a straight 8 m path along +x at 0.28 m/s with the paper's sonar layout."""
    ref = TimedPolyline(np.array([[0.0, 0.0], [8.0, 0.0]]), speed_m_s=0.28)
    ctx = PlannerContext(ref, RobotParams(), SonarLayout.paper(), 0.02)
    return make_planner(method, options, ctx)


def one_track_input(
    planner: PriorityPlanner, xy: tuple[float, float], age_s: float, robot_x: float = 3.0
) -> PlannerInput:
    """Planner input with the robot at (robot_x, 0) facing +x and one static track at xy."""
    tracks = Tracks(
        track_id=np.array([[0]]), position_m=np.array([[xy]]), velocity_m_s=np.zeros((1, 1, 2)),
        covariance=np.full((1, 1, 4, 4), np.nan), age_s=np.array([[age_s]]), n_readings=np.array([[3]]),
        last_seen_s=np.array([[0.0]]), direction=np.zeros((1, 1), dtype=np.int8),
    )  # fmt: skip
    t = robot_x / 0.28
    ref = planner.ctx.reference.sample(t)
    return PlannerInput(t, np.array([[robot_x, 0.0, 0.0]]), np.zeros((1, 3)), ref,
                        np.array([[1.0, 0.0]]), tracks, np.full((1, 6), np.nan))  # fmt: skip


def assert_kernels_agree(**options: object) -> None:
    """``priority_active`` with ``options`` ticks equally on its numba and numpy kernels (every
    state field and the reference within 1e-12, the same modes) over 50 ticks of 9 worlds of
    the conformance problem, and avoids something on the way."""
    problem = check_problem(n_worlds=9, n_ticks=50, seed=4)
    planners = [
        PriorityPlanner(ActiveOptions(**options, kernel=k), problem.context)
        for k in ("numba", "numpy")
    ]
    states = [p.init(9) for p in planners]
    engaged = 0
    for inp in problem.inputs:
        (sa, oa), (sb, ob) = (p.plan(s, inp) for p, s in zip(planners, states, strict=True))
        states = [sa, sb]
        np.testing.assert_allclose(oa.reference.pose, ob.reference.pose, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(oa.mode, ob.mode)
        for f in dataclasses.fields(sa):
            x, y = getattr(sa, f.name), getattr(sb, f.name)
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, err_msg=f.name)
        engaged += int(np.count_nonzero(oa.mode))
    assert engaged > 0


def assert_active_ticks_agree(
    options: dict, modify: Callable[[PlannerInput], PlannerInput], tol: float = 1e-9
) -> None:
    """``make_planner("priority_active", options)`` on its numba and numpy kernels gives the
    same references (within ``tol``) and modes over 50 ticks of 9 worlds of the check problem,
    each input changed by ``modify`` first, and avoids something on the way."""
    problem = check_problem(n_worlds=9, n_ticks=50, seed=4)
    planners = [
        make_planner("priority_active", {"kernel": k, **options}, problem.context)
        for k in ("numba", "numpy")
    ]
    states = [p.init(9) for p in planners]
    engaged = 0
    for inp in problem.inputs:
        inp = modify(inp)
        outs = []
        for i, p in enumerate(planners):
            states[i], out = p.plan(states[i], inp)
            outs.append(out)
        a, b = outs
        np.testing.assert_allclose(a.reference.pose, b.reference.pose, rtol=0, atol=tol)
        np.testing.assert_allclose(a.reference.velocity, b.reference.velocity, rtol=0, atol=tol)
        np.testing.assert_array_equal(a.mode, b.mode)
        engaged += int(np.count_nonzero(a.mode))
    assert engaged > 0
