"""Consistency of the track table against the truth: errors, NEES and velocity errors by situation.

Run: ``python benchmarks/bench_track_consistency.py [--families patrol,multi,circle_crossing]
[--seeds 100,200,300,400] [--runs 25] [--set perception.KEY=VALUE ...]``

Runs the benchmark's episodes (the bench's family options and seeds, ``priority_active`` with
the ``kalman`` tracker unless told otherwise) and, at every control tick, takes the table the
planner reads (position, velocity, their covariance, age, time of the last echo) and the true
obstacles (centres, velocities). Each live track is matched to the nearest true obstacle centre
(within ``--match-m``; farther ones count as unmatched). Per track-tick: the position error
[m], its NEES e' P_pos⁻¹ e (2 on average if the covariance is consistent; 5.99 is the 95 %
point of chi² with 2 degrees of freedom), the velocity error [m/s] and the velocity NEES.
The rows split the track-ticks by situation: newborn (age < 1 s), updated this tick, coasting
by time since the last echo, within 2 s after the true obstacle turned (its velocity against
that 0.1 s earlier: a negative dot product), and near the robot (edge-to-edge gap < 1 m).

Columns: track-ticks; position error mean, median and 95th percentile [m]; median position
standard deviation (root of half the trace) [m]; mean NEES and the share above 5.99; the same
for the "edge" centre (the true centre moved along the line of sight by the radius the table
reports minus the true one: where a disc of the reported radius would have the true near
edge); mean velocity error [m/s] and mean velocity NEES.

The tables are the run's; the simulator's loop is wrapped here only to record the table's
covariance, age and last echo time and the obstacles' velocities besides the usual channels.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

import numpy as np

from mecanav.bench.config import method_overrides, resolve
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import apply_overrides, parse_overrides, with_methods
from mecanav.sim import simulator

EXTRA = ("c_cov", "c_age", "c_seen", "c_rad", "c_vel_true")
"""The channels this script adds to the run's recording."""
CHANNELS = ("state", "obstacles", "track_id", "track_pos", "track_vel", *EXTRA)
TURN_WINDOW_S = 2.0
"""A track-tick counts as "after a turn" within this long after its obstacle turned [s]."""
NEAR_GAP_M = 1.0
"""... as "near the robot" with its obstacle's edge within this of the robot's [m]."""


def _install_recording() -> None:
    """Wrap the simulator's sense and decide phases to add :data:`EXTRA` to each tick."""
    run_cls = simulator._Run
    if getattr(run_cls, "_consistency", False):
        return
    sense, decide, at = run_cls.sense, run_cls.decide, run_cls._obstacles_at

    def obstacles_at(self, k, t, obstacles):
        centres, velocities = at(self, k, t, obstacles)
        self._c_vel = velocities
        return centres, velocities

    def sense_rec(self, k, t):
        out = sense(self, k, t)
        out["c_vel_true"] = np.array(self._c_vel)
        return out

    def decide_rec(self, k, t, chans):
        tau = decide(self, k, t, chans)
        tracks = self.tracks
        chans["c_cov"] = np.array(tracks.covariance)
        chans["c_age"] = np.array(tracks.age_s)
        chans["c_seen"] = t - np.array(tracks.last_seen_s)
        chans["c_rad"] = np.array(tracks.radius_m)
        return tau

    run_cls._obstacles_at, run_cls.sense, run_cls.decide = obstacles_at, sense_rec, decide_rec
    run_cls._consistency = True


def episode_batch(
    family: str,
    seed: int,
    indices: Sequence[int],
    method: str,
    overrides: dict,
    perception: str = "kalman",
) -> tuple:
    """The batch (one world per episode of ``indices`` of ``family`` at bench ``seed``, with
    the tracker ``perception``) and the recording run's simulation settings."""
    config = resolve(
        families=[family],
        methods=[method],
        perceptions=[perception],
        runs=max(indices) + 1,
        seed=seed,
        overrides=overrides,
    )
    setup = config.families[0]
    fam = make_family(family, setup.options)
    method = config.methods[0]
    scenarios = []
    for i in indices:
        s = with_methods(fam.episode(seed, i).scenario, method, perception)
        s = apply_overrides(s, method_overrides(config.overrides, method))
        scenarios.append(s)
    return build_batch(scenarios), dataclasses.replace(scenarios[0].simulation, record=True)


def episode_recordings(family: str, seed: int, runs: int, method: str, overrides: dict) -> list:
    """The recordings (one world each) of episodes 0..runs-1 of ``family`` at bench ``seed``."""
    batch, sim = episode_batch(family, seed, range(runs), method, overrides)
    rec = simulator.run(batch, sim, channels=CHANNELS)
    return [rec.world(j) for j in range(rec.n_worlds)]


def _turn_times(vel: np.ndarray, t: np.ndarray, lag: int) -> np.ndarray:
    """(T, K) time of each obstacle's latest turn up to each tick [s] (-inf: none yet)."""
    last = np.full(vel.shape[:2], -np.inf)
    dot = np.einsum("tki,tki->tk", vel[lag:], vel[:-lag])
    turned = np.zeros(vel.shape[:2], dtype=bool)
    turned[lag:] = dot < 0.0
    current = np.full(vel.shape[1], -np.inf)
    for i in range(vel.shape[0]):  # (over ticks of one episode's table, not the hot path)
        current = np.where(turned[i], t[i], current)
        last[i] = current
    return last


def track_ticks(rec, match_m: float) -> dict[str, np.ndarray]:
    """Per live track-tick of one recording: errors, NEES and the situation flags."""
    c = rec.channels
    ids, pos, vel = c["track_id"][:, 0], c["track_pos"][:, 0], c["track_vel"][:, 0]
    cov, age, since = c["c_cov"][:, 0], c["c_age"][:, 0], c["c_seen"][:, 0]
    active = np.asarray(rec.meta["obstacle_active"])[0]
    obs, obs_v = c["obstacles"][:, 0][:, active], c["c_vel_true"][:, 0][:, active]
    radius = np.asarray(rec.meta["obstacle_radius_m"])[0][active]
    robot = c["state"][:, 0, :2]
    t = rec.t
    lag = max(1, round(0.1 / float(rec.meta["control_period_s"])))
    turn_t = _turn_times(obs_v, t, lag)
    tick, slot = np.nonzero(ids >= 0)
    p = pos[tick, slot]
    d = np.linalg.norm(obs[tick] - p[:, None, :], axis=2)  # (M, K)
    k = np.argmin(d, axis=1)
    matched = d[np.arange(k.size), k] <= match_m
    e = p - obs[tick, k]
    # The centre a disc of the reported radius would have with the true near edge (seen from
    # the robot): a wrong radius moves the centre along the line of sight, not the edge.
    u = obs[tick, k] - robot[tick]
    u /= np.maximum(np.linalg.norm(u, axis=1), 1e-9)[:, None]
    e_edge = e + (radius[k] - c["c_rad"][:, 0][tick, slot])[:, None] * u
    ev = vel[tick, slot] - obs_v[tick, k]
    P = cov[tick, slot]
    return {
        "matched": matched,
        "err": np.linalg.norm(e, axis=1),
        "nees": _quad(e, P[:, :2, :2]),
        "err_edge": np.linalg.norm(e_edge, axis=1),
        "nees_edge": _quad(e_edge, P[:, :2, :2]),
        "std": np.sqrt(0.5 * (P[:, 0, 0] + P[:, 1, 1])),
        "verr": np.linalg.norm(ev, axis=1),
        "vnees": _quad(ev, P[:, 2:, 2:]),
        "age": age[tick, slot],
        "since": since[tick, slot],
        "after_turn": t[tick] - turn_t[tick, k] <= TURN_WINDOW_S,
        "near": np.linalg.norm(robot[tick] - obs[tick, k], axis=1)
        - radius[k]
        - float(rec.meta["robot_radius_m"])
        < NEAR_GAP_M,
    }


def _quad(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """e' P⁻¹ e per row (NaN where P is singular or not finite)."""
    det = P[:, 0, 0] * P[:, 1, 1] - P[:, 0, 1] * P[:, 1, 0]
    with np.errstate(all="ignore"):
        q = (P[:, 1, 1] * e[:, 0] ** 2 - 2 * P[:, 0, 1] * e[:, 0] * e[:, 1]) + P[:, 0, 0] * e[
            :, 1
        ] ** 2
        return np.where(det > 0, q / det, np.nan)


SITUATIONS = (
    ("all", lambda r: np.ones_like(r["err"], dtype=bool)),
    ("newborn (age < 1 s)", lambda r: r["age"] < 1.0),
    ("updated this tick", lambda r: r["since"] <= 1e-9),
    ("coasting < 0.5 s", lambda r: (r["since"] > 1e-9) & (r["since"] < 0.5)),
    ("coasting 0.5-1 s", lambda r: (r["since"] >= 0.5) & (r["since"] < 1.0)),
    ("coasting 1-2 s", lambda r: (r["since"] >= 1.0) & (r["since"] < 2.0)),
    ("coasting >= 2 s", lambda r: r["since"] >= 2.0),
    ("after a turn (< 2 s)", lambda r: r["after_turn"]),
    ("near robot (gap < 1 m)", lambda r: r["near"]),
)


def table(rows: dict[str, np.ndarray]) -> str:
    """The consistency table of pooled track-ticks ``rows``."""
    head = (
        f"{'situation':<24}{'n':>7}{'err m':>7}{'med m':>7}{'p95 m':>7}{'std m':>7}{'NEES':>7}"
        f"{'>5.99':>6}{'edge m':>7}{'NEESe':>7}{'>5.99':>6}{'verr':>6}{'vNEES':>7}"
    )
    out = [head]
    m = rows["matched"]
    for name, pick in SITUATIONS:
        s = pick(rows) & m
        if not np.any(s):
            out.append(f"{name:<24}{0:>8}")
            continue
        nees, nees_e = rows["nees"][s], rows["nees_edge"][s]
        ok = np.isfinite(nees)
        out.append(
            f"{name:<24}{int(s.sum()):>7}{np.mean(rows['err'][s]):>7.3f}"
            f"{np.median(rows['err'][s]):>7.3f}"
            f"{np.percentile(rows['err'][s], 95):>7.3f}{np.median(rows['std'][s]):>7.3f}"
            f"{np.mean(nees[ok]):>7.1f}{100 * np.mean(nees[ok] > 5.99):>5.0f}%"
            f"{np.mean(rows['err_edge'][s]):>7.3f}{np.mean(nees_e[ok]):>7.1f}"
            f"{100 * np.mean(nees_e[ok] > 5.99):>5.0f}%"
            f"{np.mean(rows['verr'][s]):>6.3f}{np.nanmean(rows['vnees'][s]):>7.1f}"
        )
    out.append(f"unmatched track-ticks: {int(np.sum(~m))} of {m.size}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="patrol,multi,circle_crossing")
    ap.add_argument("--seeds", default="100,200,300,400")
    ap.add_argument("--runs", type=int, default=25, help="episodes per family and seed")
    ap.add_argument("--method", default="priority_active")
    ap.add_argument("--match-m", type=float, default=0.6)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    args = ap.parse_args(argv)
    _install_recording()
    seeds = [int(s) for s in args.seeds.split(",")]
    if {0, 9, 500, 600} & set(seeds):
        sys.exit("use tuning seeds (not 0, 9, 500, 600)")
    for family in args.families.split(","):
        pooled: dict[str, list[np.ndarray]] = {}
        for seed in seeds:
            overrides = parse_overrides(args.sets)
            for rec in episode_recordings(family, seed, args.runs, args.method, overrides):
                for key, value in track_ticks(rec, args.match_m).items():
                    pooled.setdefault(key, []).append(value)
        rows = {k: np.concatenate(v) for k, v in pooled.items()}
        print(f"\n{family}: seeds {args.seeds}, {args.runs} episodes each, {args.method}")
        print(table(rows), flush=True)


if __name__ == "__main__":
    main()
