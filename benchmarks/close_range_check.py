"""Close-range check: track accuracy and contacts of crossings that come near the robot.

Runs 56 crossings of a straight path (v = 0.1-0.25 m/s, both sides, leads -1 ... 2 s, crossing
4 m along the path; the robot avoids with ``priority_predictive``) as one batch per tracker
method and reports, per case and pooled over all cases:

- position error: distance from the true obstacle centre to the nearest valid track centre;
- velocity error: |v̂ - v| of that track (vector difference);
- "no track": share of the counted ticks without any valid track;
- contact: the centre distance fell below R + R_ob = 0.4 m at some tick.

A tick counts when the obstacle is within ``--near`` (1.5 m) of the robot, centre to centre,
and inside some sensor's cone (noise-free cone model of the simulator) now or within the last
``--recent`` (0.5 s). Ticks at which the obstacle is in the blind sector behind the ±90°
sensors and has been for longer are left out: no tracker can be judged there. The error
percentiles are over the counted ticks with a track.

Run:  python benchmarks/close_range_check.py [kalman two_point ...] [--seeds 1 2 3]
      [--dropout 0.05] [--sonar-fov 21] [--set field=value ...]
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import numpy as np

from bench_perception import config_for, parse_overrides  # the same --set field=value parsing
from mecanav.reproduce import with_method
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.sensing.sonar import SonarConfig, exact_ranges, sensor_poses
from mecanav.sim.recording import Recording
from mecanav.sim.simulator import run

SPEEDS_M_S = (0.1, 0.15, 0.2, 0.25)
LEADS_S = (-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0)
CONTACT_M = 0.4
"""Robot radius plus obstacle radius: centre distances below this are a contact [m]."""


def cases(seed: int = 1) -> list[Crossing]:
    """The 56 crossings: every speed, side and lead, crossing 4 m along the path."""
    return [
        Crossing(v, side, 4.0, lead, seed)
        for v in SPEEDS_M_S
        for side in (1, -1)
        for lead in LEADS_S
    ]


@dataclass(frozen=True)
class CaseResult:
    """Figures of one crossing."""

    pos_err_m: np.ndarray
    """Position errors [m] of the counted ticks with a track."""
    vel_err_m_s: np.ndarray
    """Velocity errors [m/s] of the counted ticks with a track."""
    n_counted: int
    """Ticks that count (near and seen now or recently)."""
    n_missing: int
    """Counted ticks without any valid track."""
    contact: bool
    min_gap_m: float
    """Smallest centre distance [m]."""


def _seen_recently(in_cone: np.ndarray, t_s: np.ndarray, recent_s: float) -> np.ndarray:
    """(T,) True where ``in_cone`` (T,) held at some tick within the last ``recent_s``."""
    last = np.where(in_cone, t_s, -np.inf)
    last = np.maximum.accumulate(last)
    return t_s - last <= recent_s + 1e-9


def analyse(
    rec: Recording, i: int, sonar: SonarConfig, near_m: float, recent_s: float
) -> CaseResult:
    """Figures of world ``i`` of a recording made with the sonar ``sonar``."""
    w = rec.world(i)
    t = w.t
    state = w.channels["state"][:, 0]
    obs = w.channels["obstacles"][:, 0, 0]
    obs_vel = np.gradient(obs, t, axis=0)
    ids = w.channels["track_id"][:, 0]
    tpos, tvel = w.channels["track_pos"][:, 0], w.channels["track_vel"][:, 0]
    layout = w.meta["sonar_layout"]
    radius = float(np.asarray(w.meta["obstacle_radius_m"]).reshape(-1)[0])
    poses = sensor_poses(layout, state[:, :3])
    ones = np.ones((t.size, 1))
    exact = exact_ranges(
        poses, obs[:, None, :], radius * ones, ones > 0, sonar.fov_rad, 0.0, sonar.range_max_m
    )
    in_cone = np.any(np.isfinite(exact), axis=1)
    gap = np.linalg.norm(obs - state[:, :2], axis=1)
    counted = (gap < near_m) & _seen_recently(in_cone, t, recent_s)
    dist = np.linalg.norm(tpos - obs[:, None, :], axis=2)
    dist = np.where(ids >= 0, dist, np.inf)
    j = np.argmin(dist, axis=1)
    rows = np.arange(t.size)
    has = np.isfinite(dist[rows, j])
    ok = counted & has
    vel_err = np.linalg.norm(tvel[rows, j] - obs_vel, axis=1)
    return CaseResult(
        pos_err_m=dist[rows, j][ok],
        vel_err_m_s=vel_err[ok],
        n_counted=int(counted.sum()),
        n_missing=int((counted & ~has).sum()),
        contact=bool(np.any(gap < CONTACT_M)),
        min_gap_m=float(gap.min()),
    )


def _pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else float("nan")


def check(
    method: str,
    overrides: dict[str, object],
    near_m: float,
    recent_s: float,
    verbose: bool,
    seed: int = 1,
    sonar: SonarConfig | None = None,
) -> dict[str, float]:
    """Run the batch with one tracker and print its table; return the pooled figures.

    ``seed`` seeds every world's noise; ``sonar`` replaces the simulated sonar (not the
    tracker's model of it), e.g. with dropouts or a wider beam.
    """
    perception = config_for(method, overrides)
    base = dataclasses.replace(
        with_method(straight_base(), "priority_predictive"), perception=perception
    )
    if sonar is not None:
        base = dataclasses.replace(base, sonar=sonar)
    crossings = cases(seed)
    scs = [crossing_scenario(base, c) for c in crossings]
    rec = run(build_batch(scs), scs[0].simulation)
    results = [analyse(rec, i, scs[0].sonar, near_m, recent_s) for i in range(len(crossings))]
    label = method + "".join(f" {k}={v}" for k, v in overrides.items()) + f" seed={seed}"
    print(f"\n== {label}")
    if verbose:
        print(
            f"{'case':>26} | {'pos err med/p90 [m]':>19} | {'vel err med/p90 [m/s]':>21} |"
            f" {'ticks':>5} {'none':>5} | {'min gap':>7} contact"
        )
        for c, r in zip(crossings, results, strict=True):
            name = f"v={c.speed_m_s:.2f} side={c.side:+d} lead={c.lead_s:+.1f}"
            print(
                f"{name:>26} | {_pct(r.pos_err_m, 50):8.3f} {_pct(r.pos_err_m, 90):10.3f} |"
                f" {_pct(r.vel_err_m_s, 50):9.3f} {_pct(r.vel_err_m_s, 90):11.3f} |"
                f" {r.n_counted:5d} {r.n_missing:5d} | {r.min_gap_m:7.3f} {r.contact}"
            )
    pos = np.concatenate([r.pos_err_m for r in results])
    vel = np.concatenate([r.vel_err_m_s for r in results])
    counted = sum(r.n_counted for r in results)
    missing = sum(r.n_missing for r in results)
    out = {
        "contacts": float(sum(r.contact for r in results)),
        "pos_med": _pct(pos, 50),
        "pos_p90": _pct(pos, 90),
        "vel_med": _pct(vel, 50),
        "vel_p90": _pct(vel, 90),
        "no_track": missing / max(counted, 1),
    }
    print(
        f"{label}: contacts {int(out['contacts'])}/{len(crossings)}; near-robot position error"
        f" median {out['pos_med']:.3f} m, p90 {out['pos_p90']:.3f} m; velocity error median"
        f" {out['vel_med']:.3f} m/s, p90 {out['vel_p90']:.3f} m/s; no track"
        f" {100 * out['no_track']:.1f}% of {counted} ticks"
    )
    return out


def main() -> None:
    """Run the check for each method and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("methods", nargs="*", default=["kalman"], help="tracker methods")
    ap.add_argument("--near", type=float, default=1.5, help="centre distance that counts [m]")
    ap.add_argument("--recent", type=float, default=0.5, help="time since in a cone [s]")
    ap.add_argument("--quiet", action="store_true", help="summary lines only")
    ap.add_argument("--seeds", type=int, nargs="*", default=[1], help="noise seeds, a batch each")
    ap.add_argument("--dropout", type=float, default=0.0, help="simulated sonar dropout rate")
    ap.add_argument("--sonar-fov", type=float, default=15.0, help="simulated sonar cone [deg]")
    ap.add_argument("--set", nargs="*", default=[], help="[perception] overrides field=value")
    args = ap.parse_args()
    overrides = parse_overrides(args.set)
    sonar = SonarConfig(fov_deg=args.sonar_fov, dropout_prob=args.dropout)
    for method in args.methods:
        totals = [
            check(method, overrides, args.near, args.recent, not args.quiet, seed, sonar)
            for seed in args.seeds
        ]
        if len(totals) > 1:
            contacts = sum(int(t["contacts"]) for t in totals)
            print(f"{method}: {contacts} contacts in {len(totals)} x {len(cases())} crossings")


if __name__ == "__main__":
    main()
