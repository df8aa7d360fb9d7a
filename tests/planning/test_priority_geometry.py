"""Geometry of the priority avoidance: feasibility from predicted closest approaches, and the
compact (valid pairs only) evaluation equal, bit for bit, to the dense one over every slot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from priority_helpers import one_track_input, straight_planner

from mecanav.planning.avoidance import geometry as geo
from mecanav.planning.avoidance.priority import STOP, PriorityPlanner
from mecanav.planning.paths import NAMED_PATHS
from mecanav.planning.reference import TimedPolyline


def _dense_closest_along(robot, pos, vel, ts):
    """Every (world, option, object) triple: rollouts (N, V, M, 2), objects (N, T, 2)."""
    obj = pos[:, :, None, :] + vel[:, :, None, :] * ts[:, None]
    d = robot[:, :, None, :, :] - obj[:, None, :, :, :]  # (N, V, T, M, 2)
    d0, dd = d[..., :-1, :], np.diff(d, axis=-2)
    dd2 = np.sum(dd * dd, axis=-1)
    frac = np.clip(-np.sum(d0 * dd, axis=-1) / np.maximum(dd2, 1e-12), 0.0, 1.0)
    gap = d0 + dd * frac[..., None]
    dist = np.hypot(gap[..., 0], gap[..., 1])
    k = np.argmin(dist, axis=-1)
    closest = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]
    when = (k + np.take_along_axis(frac, k[..., None], axis=-1)[..., 0]) * (ts[1] - ts[0])
    return closest, when


def _dense_rollouts(planner: PriorityPlanner, s, p):
    """Every option sampled on its own (N * V * M reference samples)."""
    ts = planner.ts
    n, c = len(s.progress_s), len(planner.names)
    rate = np.concatenate([np.broadcast_to(planner.cand_rate, (n, c)), np.ones((n, 1)),
                           s.rate[:, None]], axis=1)  # fmt: skip
    lat = np.concatenate([np.broadcast_to(planner.cand_lat * planner.speed, (n, c)),
                          np.zeros((n, 1)), s.lateral_m_s[:, None]], axis=1)  # fmt: skip
    offset = s.offset_m[:, None, None] + lat[..., None] * ts
    back = np.sign(s.offset_m)[:, None] * np.maximum(
        np.abs(s.offset_m)[:, None] - planner.return_speed * ts, 0.0
    )
    offset[:, -2] = back
    ref = planner.ctx.reference
    tau = np.clip(s.progress_s[:, None, None] + rate[..., None] * ts, 0.0, ref.duration_s)
    sample = ref.sample(tau.ravel())
    _, normal = planner._frame(sample)
    xy = sample.pose[:, :2] + offset.reshape(-1, 1) * normal
    xy = xy.reshape(*tau.shape, 2)
    return xy - xy[:, :, :1] + p[:, None, None, :]


def _random_state(planner: PriorityPlanner, n: int, rng: np.random.Generator):
    duration = planner.ctx.reference.duration_s
    return dataclasses.replace(
        planner.init(n),
        progress_s=rng.uniform(-1.0, duration + 2.0, n),
        rate=rng.choice([1.0, 0.5, 0.0, -0.5, 0.3], n),
        offset_m=rng.uniform(-0.8, 0.8, n) * rng.integers(0, 2, n),
        lateral_m_s=rng.uniform(-0.3, 0.3, n),
    )


def test_feasibility_predicts_contact() -> None:
    """Straight on into an obstacle standing on the path is infeasible; sideways is not."""
    planner = straight_planner()
    state = dataclasses.replace(planner.init(1), progress_s=np.array([5.0]))
    inp = one_track_input(planner, (1.0, 0.0), 2.0, robot_x=0.3)
    valid, pos, vel, _ = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    base = planner.ctx.reference.sample(state.progress_s)
    _, normal = planner._frame(base)
    cand_v = planner._candidate_velocities(base.velocity, normal)
    _, _, world, col = geo.pairs(valid)
    closest, _ = geo.closest_straight(
        inp.pose[world, :2], cand_v[world], pos[world, col], vel[world, col], planner.o.horizon_s
    )
    now = np.linalg.norm(pos - inp.pose[:, None, :2], axis=2)
    feasible = planner._clear(closest[:, :, None], now, valid, 0.0)[0]
    names = planner.names
    assert not feasible[names.index(0.0)]
    assert feasible[names.index(90.0)] and feasible[names.index(-90.0)]
    assert feasible[names.index(STOP)]


@pytest.mark.parametrize("shape", ["question_mark_1", "straight"])
@pytest.mark.parametrize("heading", ["tangent", "fixed"])
def test_rollouts_sampled_once_per_rate_equal_every_option_sampled_alone(shape, heading) -> None:
    points = NAMED_PATHS[shape].points_m if shape in NAMED_PATHS else [[0, 0], [8, 0]]
    ref = TimedPolyline(np.asarray(points, float), speed_m_s=0.28, heading=heading)
    template = straight_planner("priority_predictive")
    planner = PriorityPlanner(template.o, dataclasses.replace(template.ctx, reference=ref))
    rng = np.random.default_rng(3)
    s = _random_state(planner, 40, rng)
    p = rng.uniform(-3, 3, (40, 2))
    active = np.sort(rng.choice(40, 17, replace=False))
    dense = _dense_rollouts(planner, s, p)[active]
    np.testing.assert_array_equal(planner._rollouts(s, p, active), dense)


def test_closest_along_over_valid_pairs_equals_the_dense_evaluation() -> None:
    rng = np.random.default_rng(0)
    n, v, t, m = 30, 14, 9, 7
    ts = np.linspace(0.0, 3.0, m)
    robot = np.cumsum(rng.normal(0, 0.2, (n, v, m, 2)), axis=2)
    pos, vel = rng.uniform(-2, 2, (n, t, 2)), rng.normal(0, 0.3, (n, t, 2))
    vel[:, ::3] = 0.0  # standing objects
    valid = rng.random((n, t)) < 0.2
    valid[5] = False  # a world with nothing
    active, row, world, col = geo.pairs(valid)
    assert set(active) == set(np.nonzero(valid.any(axis=1))[0])
    closest, when = geo.closest_along(robot[active][row], pos[world, col], vel[world, col], ts)
    dense_c, dense_w = _dense_closest_along(robot, pos, vel, ts)
    np.testing.assert_array_equal(closest, dense_c[world, :, col])
    np.testing.assert_array_equal(when, dense_w[world, :, col])


def test_closest_along_is_the_minimum_over_the_pieces() -> None:
    """The exact closest approach matches a fine sampling of every piece, and its time."""
    rng = np.random.default_rng(1)
    ts = np.linspace(0.0, 3.0, 7)
    robot = np.cumsum(rng.normal(0, 0.3, (50, 1, 7, 2)), axis=2)
    pos, vel = rng.uniform(-2, 2, (50, 2)), rng.normal(0, 0.3, (50, 2))
    closest, when = geo.closest_along(robot, pos, vel, ts)
    fine = np.linspace(0.0, 3.0, 6001)
    rx = np.stack([np.interp(fine, ts, robot[i, 0, :, k]) for i in range(50) for k in (0, 1)])
    rx = rx.reshape(50, 2, -1)
    obj = pos[:, :, None] + vel[:, :, None] * fine
    dist = np.hypot(*(rx - obj).transpose(1, 0, 2))
    np.testing.assert_allclose(closest[:, 0], dist.min(axis=1), atol=1e-5)
    assert np.all(closest[:, 0] <= dist.min(axis=1) + 1e-12)
    np.testing.assert_allclose(when[:, 0], fine[dist.argmin(axis=1)], atol=2e-3)


def test_closest_straight_over_valid_pairs_equals_the_dense_evaluation() -> None:
    rng = np.random.default_rng(2)
    n, v, t = 20, 12, 8
    p, vopt = rng.uniform(-1, 1, (n, 2)), rng.normal(0, 0.3, (n, v, 2))
    pos, vel = rng.uniform(-2, 2, (n, t, 2)), rng.normal(0, 0.3, (n, t, 2))
    valid = rng.random((n, t)) < 0.3
    _, _, world, col = geo.pairs(valid)
    closest, when = geo.closest_straight(
        p[world], vopt[world], pos[world, col], vel[world, col], 3.0
    )
    dp = (p[:, None, :] - pos)[:, None, :, :]
    dv = vopt[:, :, None, :] - vel[:, None, :, :]
    t_star = np.clip(
        -np.sum(dp * dv, axis=-1) / np.maximum(np.sum(dv * dv, axis=-1), 1e-12), 0, 3.0
    )
    gap = dp + dv * t_star[..., None]
    np.testing.assert_array_equal(closest, np.hypot(gap[..., 0], gap[..., 1])[world, :, col])
    np.testing.assert_array_equal(when, t_star[world, :, col])
