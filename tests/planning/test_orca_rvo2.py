"""``orca`` against the reference implementation RVO2 (``pyrvo``, the ``compare`` extra).

RVO2 computes in single precision. Run on the same single-precision inputs, our ORCA lines
and linear programs in single precision must give RVO2's velocities (the arithmetic follows
RVO2's formulas term for term); in double precision, as the planner runs, they agree to
RVO2's rounding.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pyrvo

from mecanav.perception.base import Tracks
from mecanav.planning.avoidance import orca_lp
from mecanav.planning.avoidance.command import path_targets
from mecanav.planning.avoidance.orca import OrcaOptions
from mecanav.reproduce import with_method
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.sim.simulator import run
from mecanav.world.obstacles import obstacle_states

F32 = np.float32


@dataclasses.dataclass(frozen=True)
class Config:
    """One agent among neighbours, every value exactly representable in single precision."""

    position: np.ndarray
    velocity: np.ndarray
    preferred: np.ndarray
    radius: float
    max_speed: float
    time_horizon: float
    time_step: float
    others: np.ndarray
    """(K, 2) neighbour centres."""
    other_velocity: np.ndarray
    other_radius: np.ndarray


def random_config(rng: np.random.Generator) -> Config:
    k = int(rng.integers(1, 9))
    p = rng.uniform(-1, 1, 2).astype(F32)
    return Config(
        position=p,
        velocity=rng.uniform(-0.5, 0.5, 2).astype(F32),
        preferred=rng.uniform(-0.8, 0.8, 2).astype(F32),
        radius=F32(rng.uniform(0.1, 0.3)),
        max_speed=F32(rng.uniform(0.3, 1.0)),
        time_horizon=F32(rng.uniform(0.5, 5.0)),
        time_step=F32(0.02) if rng.random() < 0.5 else F32(0.1),
        # within 1.2 m, so a third of the configurations start with overlapping discs
        others=(p + rng.uniform(-1.2, 1.2, (k, 2))).astype(F32),
        other_velocity=rng.uniform(-0.6, 0.6, (k, 2)).astype(F32),
        other_radius=rng.uniform(0.05, 0.3, k).astype(F32),
    )


def rvo2(c: Config, neighbor_dist: float = 10.0, max_neighbors: int = 10):
    """RVO2's new velocity of the agent and its ORCA lines (direction, point)."""
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(float(c.time_step))
    tau = float(c.time_horizon)
    a = sim.add_agent(
        tuple(map(float, c.position)), neighbor_dist, max_neighbors, tau, tau,
        float(c.radius), float(c.max_speed), tuple(map(float, c.velocity)),
    )  # fmt: skip
    sim.set_agent_pref_velocity(a, tuple(map(float, c.preferred)))
    for q, v, r in zip(c.others, c.other_velocity, c.other_radius, strict=True):
        sim.add_agent(tuple(map(float, q)), 0.0, 0, tau, tau, float(r), 1.0, tuple(map(float, v)))
    sim.do_step()
    v = sim.get_agent_velocity(a)
    lines = [sim.get_agent_orca_line(a, i) for i in range(sim.get_agent_num_orca_lines(a))]
    return np.array([v.x, v.y]), np.array(lines)


def ours(c: Config, dtype: type) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Our ORCA lines and velocity for the same configuration, in ``dtype``."""
    rel = (c.others - c.position).astype(dtype)
    d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
    order = np.argsort(d2, kind="stable")  # RVO2 orders the neighbours nearest first
    vel = c.velocity.astype(dtype)
    radius = (dtype(c.radius) + c.other_radius.astype(dtype))[order][None]
    direction, point = orca_lp.orca_lines(
        rel[order][None], (vel - c.other_velocity.astype(dtype))[order][None], vel[None],
        radius, dtype(c.time_horizon), dtype(c.time_step), 0.5,
    )  # fmt: skip
    active = np.ones((1, len(order)), dtype=bool)
    v, feasible = orca_lp.solve(
        direction,
        point,
        active,
        np.array([c.max_speed], dtype=dtype),
        c.preferred.astype(dtype)[None],
    )
    return v[0], direction[0], point[0], bool(feasible[0])


def configs(n: int = 300) -> list[Config]:
    rng = np.random.default_rng(2011)
    return [random_config(rng) for _ in range(n)]


def test_random_configurations_give_rvo2s_lines_and_velocities() -> None:
    infeasible = colliding = 0
    for c in configs():
        ref_v, ref_lines = rvo2(c)
        v, direction, point, feasible = ours(c, F32)
        assert v.dtype == F32
        np.testing.assert_allclose(direction, ref_lines[:, 0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(point, ref_lines[:, 1], rtol=0, atol=1e-6)
        np.testing.assert_allclose(v, ref_v, rtol=0, atol=1e-6)
        infeasible += not feasible
        rel = c.others - c.position
        colliding += bool(np.any(np.hypot(*rel.T) < c.radius + c.other_radius))
    # the set covers the 3-D fallback and the overlapping-discs branch well
    assert infeasible >= 40 and colliding >= 40


def test_double_precision_agrees_to_rvo2s_rounding() -> None:
    errors = []
    for c in configs(200):
        ref_v, _ = rvo2(c)
        v, _, _, feasible = ours(c, np.float64)
        if feasible:
            errors.append(np.abs(v - ref_v).max())
    # single-precision rounding of velocities below 1 m/s through a few operations
    assert len(errors) > 100 and max(errors) < 1e-5 and np.median(errors) < 1e-6


def test_full_responsibility_leaves_no_collision_within_the_horizon() -> None:
    """With responsibility 1 a feasible velocity keeps every constant-velocity neighbour
    outside the robot's disc for the whole time horizon."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(300):
        c = random_config(rng)
        rel = (c.others - c.position).astype(float)
        radius = float(c.radius) + c.other_radius.astype(float)
        if np.any(np.hypot(*rel.T) <= radius):
            continue
        rel_vel = c.velocity.astype(float) - c.other_velocity.astype(float)
        direction, point = orca_lp.orca_lines(
            rel[None], rel_vel[None], c.velocity[None].astype(float), radius[None],
            float(c.time_horizon), 0.02, 1.0,
        )  # fmt: skip
        v, feasible = orca_lp.solve(
            direction, point, np.ones((1, len(rel)), bool), np.array([float(c.max_speed)]),
            c.preferred[None].astype(float),
        )  # fmt: skip
        if not feasible[0]:
            continue
        checked += 1
        dv = v[0] - c.other_velocity.astype(float)
        t = np.clip(np.sum(rel * dv, axis=1) / np.maximum(np.sum(dv * dv, axis=1), 1e-12), 0.0,
                    float(c.time_horizon))  # fmt: skip
        closest = np.hypot(*(rel - dv * t[:, None]).T)
        assert np.all(closest >= radius * (1 - 1e-12))
    assert checked > 50


def true_tracks(field, t: float) -> Tracks:
    """The true obstacle states at t as a track table (what the ``oracle`` tracker reports;
    with it, the scenario below can read them from ``[perception] method = "oracle"``)."""
    pos, vel = obstacle_states(field, t)
    n, k = field.active.shape
    valid = field.active
    return Tracks(
        track_id=np.where(valid, np.arange(k), -1),
        position_m=np.nan_to_num(pos),
        velocity_m_s=np.nan_to_num(vel),
        covariance=np.full((n, k, 4, 4), np.nan),
        age_s=np.full((n, k), 10.0),
        n_readings=np.full((n, k), 100),
        last_seen_s=np.full((n, k), t),
        direction=np.zeros((n, k), dtype=np.int8),
    )


class TruthSpy:
    """Wraps a planner: feeds it the true obstacle states and keeps every tick's input and
    state, so the test can replay each decision through RVO2."""

    def __init__(self, planner, field) -> None:
        self.planner, self.field, self.calls = planner, field, []

    def init(self, n_worlds: int):
        return self.planner.init(n_worlds)

    def plan(self, state, inp):
        inp = dataclasses.replace(inp, tracks=true_tracks(self.field, inp.t_s))
        new, out = self.planner.plan(state, inp)
        self.calls.append((inp, state, new))
        return new, out


def test_crossing_scenario_first_100_ticks_match_rvo2() -> None:
    """A crossing on a collision course: each of the first 100 decisions equals RVO2's
    (reciprocal responsibility, which is what RVO2 implements)."""
    base = with_method(straight_base(4.0), "orca")
    options = OrcaOptions(responsibility=0.5, clearance_m=0.0, echo_points=False)
    base = dataclasses.replace(base, avoidance=dataclasses.replace(base.avoidance, options=options))
    scenario = crossing_scenario(base, Crossing(0.3, 1, 0.8, 0.0, 1))
    scenario = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, duration_s=99 * 0.02)
    )
    batch = build_batch([scenario])
    spy = TruthSpy(batch.planner, batch.obstacles)
    batch.planner = spy
    run(batch, scenario.simulation)
    assert len(spy.calls) == 100
    constrained = 0
    for inp, state, new in spy.calls:
        pref = path_targets(batch.reference, state, options).preferred_m_s[0]
        c = Config(
            position=inp.pose[0, :2], velocity=inp.velocity[0, :2], preferred=pref,
            radius=batch.params.radius_m, max_speed=options.max_speed_m_s,
            time_horizon=options.time_horizon_s, time_step=0.02,
            others=inp.tracks.position_m[0], other_velocity=inp.tracks.velocity_m_s[0],
            other_radius=np.array([0.15]),
        )  # fmt: skip
        ref_v, _ = rvo2(c, options.neighbor_dist_m, options.max_neighbors)
        np.testing.assert_allclose(new.command[0, :2], ref_v, rtol=0, atol=1e-6)
        constrained += not np.allclose(ref_v, pref, atol=1e-6)

    assert constrained > 50  # the obstacle shapes most of these decisions
