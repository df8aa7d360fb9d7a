"""Benchmark of the obstacle trackers: velocity estimates on perpendicular crossings, and cost.

Accuracy. The robot drives straight along +x at 0.28 m/s from the origin (kinematic, pose
known exactly). One obstacle of radius 0.15 m crosses the path perpendicularly, moving along
+y (from the right, "right to left", direction +1) or -y (from the left, direction -1) at
0.1, 0.2, 0.3 or 0.4 m/s. It reaches the path when the robot is ``--ahead`` metres (2 m) short
of its crossing line, having started ``--lateral`` metres (1.5 m) to the side, so it crosses in
front of the robot inside the forward sensors' view. A run ends when the obstacle has gone as
far to the other side or the robot is 0.5 m short of the crossing line, whichever comes first.
The sonars use the SonarConfig defaults (HC-SR04 noise, quantization) and are fired per
``due_sensors`` at every control tick of 0.02 s. All runs (speeds × sides × seeds) form one
batch of worlds; both trackers read the same sonar readings.

Metrics, per method:

- speed / heading error: at every tick, the valid track nearest the true obstacle centre (and
  within 0.6 m of it) is the obstacle's track; at every tick at which that track is at least 1 s
  old, record | |v̂| - |v| | and the absolute wrapped difference of the headings; report the
  median over all such ticks of all runs of a speed.
- direction right ("dir"): the share of tracks (distinct ids associated with the obstacle)
  with at least 3 readings whose crossing direction, read at the last tick they were
  associated, is the true one; 0 (unknown) counts as not right. Per tick ("ticks ok/wrong"):
  of every associated tick with at least 3 readings, the shares with the true direction and
  with the opposite one (the rest report 0).

Cost. Sonar (schedule, geometry, noise; ``SonarArray.read``) plus one tracker update per
control tick, for N = 1, 64 and 1024 worlds with K = 8 moving obstacles within 3 m of each
robot, 200 ticks. Each tick keeps the fastest of 3 runs of the sequence (other processes share
the machine) and the first second is left out; each case runs in 3 fresh processes (median
reported), so the accuracy batch and the other cases before it do not change the figure
through the memory allocator's state. With the default simultaneous firing every
60 ms the sensors fire at every third tick: the median tick is one without readings, the mean
is the sustained cost, and world-ticks per second are given from the mean. "+tracks()" adds
one ``tracks()`` call per tick, as the simulator reads the track table at every control tick;
the target (250,000 world-ticks/s at N = 1024) is on that figure. The machine's load moves
these figures by several per cent: compare methods within one run.

Robustness: ``--sonar-fov``, ``--firing groups`` and ``--dropout`` change the simulated sonar
(not the trackers' model of it), e.g. a 21 degree beam as bench tests report for the HC-SR04.

Run:  python benchmarks/bench_perception.py [--seeds 25] [--set field=value ...]
Progress goes to stderr, the tables to stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np

from mecanav.perception import PerceptionConfig, make_tracker, perception_config
from mecanav.perception.base import TrackerInput
from mecanav.perception.config import option_names
from mecanav.sensing import Readings, WorldSnapshot
from mecanav.sensing.sonar import SonarArray, SonarConfig
from mecanav.world.obstacles import ObstacleField, ObstacleSpec, obstacle_states

ROBOT_SPEED_M_S = 0.28
OBSTACLE_RADIUS_M = 0.15
DT_S = 0.02
SPEEDS_M_S = (0.1, 0.2, 0.3, 0.4)
METHODS = ("two_point", "kalman")
MATCH_RADIUS_M = 0.6
MIN_AGE_S = 1.0
MIN_READINGS = 3


@dataclass(frozen=True)
class Crossings:
    """A batch of crossing runs: one obstacle per world."""

    speed_m_s: np.ndarray
    side: np.ndarray
    t_end_s: np.ndarray
    field: ObstacleField


def make_crossings(n_seeds: int, ahead_m: float, lateral_m: float) -> Crossings:
    """Worlds for every speed × side × seed, the obstacle timed to cross ahead of the robot."""
    specs, speed, side, t_end = [], [], [], []
    for v in SPEEDS_M_S:
        for sgn in (1, -1):
            t_cross = lateral_m / v
            x_line = ahead_m + ROBOT_SPEED_M_S * t_cross
            stop = t_cross + min(lateral_m / v, (ahead_m - 0.5) / ROBOT_SPEED_M_S)
            spec = ObstacleSpec(
                radius_m=OBSTACLE_RADIUS_M,
                position_m=(x_line, -sgn * lateral_m),
                velocity_m_s=(0.0, sgn * v),
            )
            for _ in range(n_seeds):
                specs.append([spec])
                speed.append(v)
                side.append(sgn)
                t_end.append(stop)
    return Crossings(
        speed_m_s=np.array(speed),
        side=np.array(side),
        t_end_s=np.array(t_end),
        field=ObstacleField.from_specs(specs),
    )


def snapshot(field: ObstacleField, t_s: float) -> WorldSnapshot:
    """The obstacles of every world at ``t_s``."""
    centres, velocities = obstacle_states(field, t_s)
    return WorldSnapshot(t_s, centres, velocities, field.radius_m, field.active)


def read_sonar(
    sonar: SonarArray,
    pose: np.ndarray,
    world: WorldSnapshot,
    t_s: float,
    seeds: np.ndarray,
    tick: int,
) -> Readings:
    """Readings of the sensors due in (t_s - DT_S, t_s]."""
    return sonar.read(pose, world, seeds, tick, t_s - DT_S, t_s)


@dataclass
class Record:
    """Per-tick data of the track associated with the obstacle, (ticks, N) arrays."""

    matched: list[np.ndarray]
    track_id: list[np.ndarray]
    velocity: list[np.ndarray]
    age: list[np.ndarray]
    n_readings: list[np.ndarray]
    direction: list[np.ndarray]

    @classmethod
    def empty(cls) -> Record:
        """A record without ticks."""
        return cls([], [], [], [], [], [])

    def add(self, tracks, truth_xy: np.ndarray, in_window: np.ndarray) -> None:
        """Store the track nearest the true obstacle centre (N, 2) for this tick."""
        gap = np.linalg.norm(tracks.position_m - truth_xy[:, None, :], axis=-1)
        gap = np.where(tracks.valid, gap, np.inf)
        j = np.argmin(gap, axis=1)[:, None]

        def pick(a: np.ndarray) -> np.ndarray:
            return np.take_along_axis(a, j.reshape(j.shape + (1,) * (a.ndim - 2)), axis=1)[:, 0]

        self.matched.append(in_window & (pick(gap) <= MATCH_RADIUS_M))
        self.track_id.append(pick(tracks.track_id))
        self.velocity.append(pick(tracks.velocity_m_s))
        self.age.append(pick(tracks.age_s))
        self.n_readings.append(pick(tracks.n_readings))
        self.direction.append(pick(tracks.direction))


def run_accuracy(
    crossings: Crossings, configs: dict[str, PerceptionConfig], sonar_config: SonarConfig
) -> dict[str, Record]:
    """Drive every world of the batch and record the obstacle's track for each method."""
    sonar = SonarArray(sonar_config)
    n = crossings.speed_m_s.size
    seeds = np.arange(n, dtype=np.uint64) + np.uint64(1000)
    trackers = {m: make_tracker(cfg, sonar) for m, cfg in configs.items()}
    states = {m: tr.init(n) for m, tr in trackers.items()}
    records = {m: Record.empty() for m in trackers}
    path_dir = np.tile([1.0, 0.0], (n, 1))
    n_ticks = math.ceil(crossings.t_end_s.max() / DT_S) + 1
    for k in range(n_ticks):
        t = k * DT_S
        pose = np.tile([ROBOT_SPEED_M_S * t, 0.0, 0.0], (n, 1))
        world = snapshot(crossings.field, t)
        inp = TrackerInput(
            t, read_sonar(sonar, pose, world, t, seeds, k), world, pose, pose, path_dir
        )
        for m, tr in trackers.items():
            states[m] = tr.update(states[m], inp)
            records[m].add(tr.tracks(states[m]), world.centres_m[:, 0], t <= crossings.t_end_s)
        if k % 250 == 0:
            print(f"  accuracy tick {k}/{n_ticks}", file=sys.stderr)
    return records


def velocity_errors(rec: Record, crossings: Crossings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-tick speed error, heading error [deg] and mask of ticks that count."""
    v = np.stack(rec.velocity)
    ok = np.stack(rec.matched) & (np.nan_to_num(np.stack(rec.age)) >= MIN_AGE_S)
    speed_err = np.abs(np.hypot(v[..., 0], v[..., 1]) - crossings.speed_m_s[None])
    true_heading = np.where(crossings.side > 0, 0.5 * np.pi, -0.5 * np.pi)
    diff = np.arctan2(v[..., 1], v[..., 0]) - true_heading[None]
    heading_err = np.degrees(np.abs(np.pi - np.mod(np.pi - diff, 2 * np.pi)))
    return speed_err, heading_err, ok


def direction_shares(
    rec: Record, crossings: Crossings, world: np.ndarray
) -> tuple[float, float, float]:
    """Direction shares over the obstacle's tracks with >= 3 readings.

    Returns:
        (share of tracks right at their last associated tick, share of ticks right, share of
        ticks wrong, i.e. the opposite sign; the rest of the ticks report 0, "unknown").
    """
    ok = np.stack(rec.matched) & (np.stack(rec.n_readings) >= MIN_READINGS) & world[None]
    direction = np.stack(rec.direction)
    right = direction == crossings.side[None]
    tick_share = float(right[ok].mean()) if ok.any() else float("nan")
    wrong = direction == -crossings.side[None]
    wrong_share = float(wrong[ok].mean()) if ok.any() else float("nan")
    ids = np.stack(rec.track_id)
    last: dict[tuple[int, int], bool] = {}
    for k, i in zip(*np.nonzero(ok), strict=True):
        last[(int(i), int(ids[k, i]))] = bool(right[k, i])
    track_share = float(np.mean(list(last.values()))) if last else float("nan")
    return track_share, tick_share, wrong_share


def accuracy_table(records: dict[str, Record], crossings: Crossings) -> dict[str, dict]:
    """Print the accuracy table and return the figures per method and speed."""
    out: dict[str, dict] = {}
    print(
        "\nVelocity estimates on perpendicular crossings (median over ticks with track age >= 1 s)"
    )
    print(
        "dir: share of tracks right at their last tick; ticks: share of ticks right / wrong"
        " (the rest report 0)"
    )
    head = f"{'speed':>6} | " + " | ".join(
        f"{m:>9} |v| err  hdg err    dir  ticks ok/wrong" for m in records
    )
    print(head)
    print("-" * len(head))
    for m in records:
        out[m] = {}
    for v in (*SPEEDS_M_S, None):
        world = np.ones_like(crossings.side, dtype=bool) if v is None else crossings.speed_m_s == v
        cells = []
        for m, rec in records.items():
            se, he, ok = velocity_errors(rec, crossings)
            sel = ok & world[None]
            s_med = float(np.median(se[sel])) if sel.any() else float("nan")
            h_med = float(np.median(he[sel])) if sel.any() else float("nan")
            tr_share, tick_share, wrong_share = direction_shares(rec, crossings, world)
            out[m][v] = (s_med, h_med, tr_share, tick_share, int(sel.sum()))
            cells.append(
                f"{'':>9} {s_med:7.3f} {h_med:8.1f}° {100 * tr_share:5.1f}%"
                f" {100 * tick_share:5.1f}/{100 * wrong_share:4.1f}%"
            )
        label = "all" if v is None else f"{v:.1f}"
        print(f"{label:>6} | " + " | ".join(cells))
    return out


def cost_field(n: int, k: int, rng: np.random.Generator) -> ObstacleField:
    """K moving obstacles scattered within 3 m of the origin in each of N worlds."""
    pos = rng.uniform(-3.0, 3.0, size=(n, k, 2))
    vel = rng.uniform(-0.4, 0.4, size=(n, k, 2))
    specs = [
        [
            ObstacleSpec(
                OBSTACLE_RADIUS_M, tuple(map(float, pos[i, j])), tuple(map(float, vel[i, j]))
            )
            for j in range(k)
        ]
        for i in range(n)
    ]
    return ObstacleField.from_specs(specs)


def run_cost(
    cfg: PerceptionConfig, n: int, n_ticks: int, repeats: int
) -> tuple[float, float, float]:
    """Wall time [s] per control tick for N worlds: (median, mean) of sonar + tracker update,
    and the mean of ``tracks()`` on top (what a consumer reading the tracks every tick adds).

    The tick sequence is run ``repeats`` times from the same start and each tick keeps its
    fastest run, which removes most of the noise of other processes; the first second (warm-up
    while the tracks are born) is left out. Obstacle states are computed outside the timed
    region (they belong to the world model).
    """
    sonar = SonarArray(SonarConfig())
    field = cost_field(n, 8, np.random.default_rng(7))
    tracker = make_tracker(cfg, sonar)
    seeds = np.arange(n, dtype=np.uint64)
    path_dir = np.tile([1.0, 0.0], (n, 1))
    ticks = []
    for k in range(n_ticks):
        t = k * DT_S
        pose = np.tile([ROBOT_SPEED_M_S * t, 0.0, 0.0], (n, 1))
        ticks.append((k, t, pose, snapshot(field, t)))
    best = np.full(n_ticks, np.inf)
    best_tracks = np.full(n_ticks, np.inf)
    for _ in range(repeats):
        state = tracker.init(n)
        for k, t, pose, world in ticks:
            t0 = time.perf_counter()
            readings = read_sonar(sonar, pose, world, t, seeds, k)
            state = tracker.update(state, TrackerInput(t, readings, world, pose, pose, path_dir))
            t1 = time.perf_counter()
            tracker.tracks(state)
            best[k] = min(best[k], t1 - t0)
            best_tracks[k] = min(best_tracks[k], time.perf_counter() - t1)
    warm = round(1.0 / DT_S)
    steady = best[warm:]
    return float(np.median(steady)), float(np.mean(steady)), float(np.mean(best_tracks[warm:]))


def run_cost_fresh(
    cfg: PerceptionConfig, n: int, n_ticks: int, repeats: int, processes: int
) -> tuple[float, float, float]:
    """:func:`run_cost` in ``processes`` fresh processes, one after the other; the median of
    each figure. A fresh process keeps what ran before (the accuracy batch, the other cases)
    from changing the measurement through the state of the memory allocator, which moves the
    figure at N = 1024 by up to 20 %."""
    runs = []
    for _ in range(processes):
        with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
            runs.append(pool.submit(run_cost, cfg, n, n_ticks, repeats).result())
    return tuple(statistics.median(r[i] for r in runs) for i in range(3))  # type: ignore[return-value]


def cost_table(
    configs: dict[str, PerceptionConfig], n_ticks: int, repeats: int, processes: int = 3
) -> dict[str, dict[int, tuple[float, float, float]]]:
    """Print the cost table; return world-ticks per second per method and N: (median tick,
    mean tick, mean tick with ``tracks()``)."""
    out: dict[str, dict[int, tuple[float, float, float]]] = {m: {} for m in configs}
    print(
        "\nCost: sonar + tracker update per control tick, K = 8 obstacles (sensors fire every"
        " 3rd tick: the median tick has no readings, the mean is the sustained rate);"
        " +tracks(): world-ticks/s when the tracks are also read every tick"
    )
    print(
        f"{'N':>6} | "
        + " | ".join(f"{m:>10} median/mean ms  world-ticks/s  +tracks()" for m in configs)
    )
    for n in (1, 64, 1024):
        cells = []
        for m, cfg in configs.items():
            print(f"  cost {m} N={n}", file=sys.stderr)
            med, mean, read = run_cost_fresh(cfg, n, n_ticks, repeats, processes)
            out[m][n] = (n / med, n / mean, n / (mean + read))
            cells.append(
                f"{'':>10} {1e3 * med:6.2f} / {1e3 * mean:6.2f}  {n / mean:12,.0f}"
                f"  {n / (mean + read):9,.0f}"
            )
        print(f"{n:>6} | " + " | ".join(cells))
    return out


def parse_overrides(items: list[str]) -> dict[str, float | str]:
    """``field=value`` pairs of the ``[perception]`` table (shared settings and the trackers'
    options), typed by the field they name."""
    types = {f.name: f.type for f in dataclasses.fields(PerceptionConfig)}
    for method in METHODS:
        options = type(PerceptionConfig(method=method).options)
        types |= {f.name: f.type for f in dataclasses.fields(options)}
    out: dict[str, float | str] = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in types or name in ("method", "options"):
            raise SystemExit(f"unknown perception setting {name!r}")
        kind = types[name]
        out[name] = (
            int(value) if kind in ("int", int) else value if kind in ("str", str) else float(value)
        )
    return out


def config_for(method: str, overrides: dict[str, float | str]) -> PerceptionConfig:
    """The config of ``method`` with the overrides that apply to it (shared or its own)."""
    own = set(PerceptionConfig.shared_names()) | set(option_names(method))
    return perception_config(method=method, **{k: v for k, v in overrides.items() if k in own})


def main() -> None:
    """Run the benchmark and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=25, help="runs per speed and side")
    ap.add_argument(
        "--ahead", type=float, default=2.0, help="robot-to-line distance at crossing [m]"
    )
    ap.add_argument("--lateral", type=float, default=1.5, help="start and end offset [m]")
    ap.add_argument("--cost-ticks", type=int, default=200, help="ticks timed per cost case")
    ap.add_argument("--cost-repeats", type=int, default=3, help="runs per cost case (best kept)")
    ap.add_argument(
        "--cost-processes", type=int, default=3, help="fresh processes per cost case (median)"
    )
    ap.add_argument("--no-cost", action="store_true", help="skip the cost table")
    ap.add_argument(
        "--with-centre",
        action="store_true",
        help='add the kalman tracker with measurement_model="centre" as a third method',
    )
    ap.add_argument(
        "--sonar-fov", type=float, default=15.0, help="true cone angle of the simulated sonar"
    )
    ap.add_argument("--firing", default="simultaneous", help="sonar firing: simultaneous|groups")
    ap.add_argument("--dropout", type=float, default=0.0, help="sonar dropout probability")
    ap.add_argument("--set", nargs="*", default=[], help="[perception] overrides field=value")
    args = ap.parse_args()
    overrides = parse_overrides(args.set)
    configs = {m: config_for(m, overrides) for m in METHODS}
    if args.with_centre:
        configs["kalman/centre"] = config_for("kalman", overrides | {"measurement_model": "centre"})
    crossings = make_crossings(args.seeds, args.ahead, args.lateral)
    print(f"accuracy: {crossings.speed_m_s.size} runs in one batch", file=sys.stderr)
    sonar_config = SonarConfig(
        fov_deg=args.sonar_fov, firing=args.firing, dropout_prob=args.dropout
    )
    if sonar_config != SonarConfig():
        print(f"sonar (truth) differs from the defaults: {sonar_config}", file=sys.stderr)
    acc = accuracy_table(run_accuracy(crossings, configs, sonar_config), crossings)
    ks, tp = acc["kalman"][None], acc["two_point"][None]
    print(
        f"\ntargets: kalman |v| err {ks[0]:.3f} <= 0.05 m/s: {ks[0] <= 0.05}; "
        f"<= two_point/3 = {tp[0] / 3:.3f}: {ks[0] <= tp[0] / 3}; "
        f"kalman direction right {100 * ks[2]:.1f}% >= 99%: {ks[2] >= 0.99}"
    )
    if not args.no_cost:
        cost = cost_table(configs, args.cost_ticks, args.cost_repeats, args.cost_processes)
        med, mean, with_tracks = cost["kalman"][1024]
        print(
            f"target: kalman at N = 1024 > 250,000 world-ticks/s with tracks() every tick: "
            f"{with_tracks:,.0f} ({with_tracks > 250_000}); update only: median tick "
            f"{med:,.0f}, mean tick {mean:,.0f}"
        )


if __name__ == "__main__":
    main()
