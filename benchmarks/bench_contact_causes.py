"""Every close pass of a benchmark run read by its cause: not tracked, track lost, track wrong, planner.

Run: ``python benchmarks/bench_contact_causes.py [--families circle_crossing,multi,patrol,head_on]
[--seeds 100,200] [--runs 200] [--perception kalman] [--set family.speed_m_s=[0.1,0.28] ...]
[--store DIR/results.sqlite]``

Re-runs the benchmark's episodes (the bench's family options and seeds, ``priority_active``
unless told otherwise) with a recording (the way of ``bench_track_consistency.py``: the
table the planner reads, its covariance, age and time of the last echo, the true obstacles'
velocities) and, for every episode whose closest edge-to-edge pass is under ``--close-m``
(0.10 m; below 0 is a contact), takes the obstacle of that closest pass and the onset of the
pass (the first tick of the run of ticks under ``--close-m`` that holds it: at the pass itself
a disc inside the robot's rim has long stopped echoing), and sorts the episode into one cause
by the tracks at the onset and over the seconds before it:

- (a) ``untracked``: no track centre within ``--match-m`` (0.6 m) of the obstacle's centre in
  the ``--untracked-s`` (3 s) before the onset. Printed: whether the obstacle was ever inside
  a sonar cone (its disc meeting the cone within range) before the onset, and in those 3 s.
- (b) ``lost``: tracked in those 3 s, but at the onset no track is within ``--match-m``
  (``ended``) or the nearest one took no echo for more than ``--stale-s`` (0.5 s, ``coasting``).
- (c) ``wrong``: the nearest track fresh at the onset, but its position error averaged over the
  ``--window-s`` (2 s) before the onset above ``--err-m`` (0.1 m) or its velocity error above
  ``--verr-m-s`` (0.1 m/s); printed with the mean position NEES.
- (d) ``planner``: tracked well. Printed: the share of the window's ticks in each planner
  mode, whether the obstacle was faster than the robot's mean speed over the window, whether it
  came from behind (bearing from the robot's direction of travel beyond 90° at the window's
  start), and the robot's speed at the onset (near 0: it was standing when reached).

For every episode: the obstacle's bearing from the robot's heading and from its direction of
travel 1 s before the onset, and where that bearing lies for the cones ("cone", "gap" between
two cones, "behind" beyond ±97.5°; counted per cause over the contacts).

Counts per family and cause, then up to ``--examples`` episodes per cause (seed, episode,
time, clearance, bearing, errors). With ``--store`` (a bench store of the same method,
tracker, seeds and options) only its episodes with ``min_clearance_m`` under ``--close-m`` are
re-run, which is much faster; the report seeds 0, 9, 500 and 600 are refused.

With ``--floor-episodes 16,168`` (one family, one seed) those episodes are instead re-run one
by one with the error floor's input logged (``priority_active_error.error_floor`` wrapped):
per episode, its end, and per track the floor widened: track-ticks, time span, speed (median
and largest), σ_v, age, readings, time since its echo, how far its centre got from where it
was born, its distance to the nearest true obstacle's centre and the robot's least distance.
"""

from __future__ import annotations

import argparse
import math
import sqlite3
import sys
from collections import Counter, defaultdict

import numpy as np

from bench_track_consistency import CHANNELS, _install_recording, episode_batch
from mecanav.scenario.overrides import parse_overrides
from mecanav.sim import simulator
from mecanav.types import MODES

CAUSES = ("untracked", "lost", "wrong", "planner")
"""The four causes, (a)-(d)."""


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into (-pi, pi] [rad]."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def in_cone(
    pose: np.ndarray, centre: np.ndarray, radius: float, layout, fov_rad, rmax
) -> np.ndarray:
    """(T,) whether a disc of ``radius`` at ``centre`` (T, 2) meets any sonar cone of a robot at
    ``pose`` (T, 3) within the range ``rmax`` [m]."""
    mount = np.asarray(layout.mount_angle_rad)
    point = np.asarray(layout.pointing_angle_rad)
    th = pose[:, 2:3]
    sx = pose[:, 0:1] + layout.mount_radius_m * np.cos(th + mount)
    sy = pose[:, 1:2] + layout.mount_radius_m * np.sin(th + mount)
    vx, vy = centre[:, 0:1] - sx, centre[:, 1:2] - sy
    d = np.hypot(vx, vy)
    off = np.abs(_wrap(np.arctan2(vy, vx) - th - point))
    half = np.arcsin(np.clip(radius / np.maximum(d, 1e-9), 0.0, 1.0))
    return np.any((off - half <= 0.5 * fov_rad) & (d - radius <= rmax), axis=1)


def sector(bearing_deg: float) -> str:
    """Where a bearing from the heading [deg] lies for the paper's six cones: "cone" (within
    7.5° of 0°, ±45° or ±90°), "gap" (between them) or "behind" (beyond ±97.5°)."""
    b = abs(bearing_deg)
    if b > 97.5:
        return "behind"
    return "cone" if min(b, abs(b - 45.0), abs(b - 90.0)) <= 7.5 else "gap"


def _errors(e: np.ndarray, ev: np.ndarray, P: np.ndarray) -> dict:
    """Mean position error [m], velocity error [m/s] and position NEES of matched ticks with
    position errors ``e`` (M, 2), velocity errors ``ev`` (M, 2) and covariances ``P`` (M, 2, 2)."""
    with np.errstate(all="ignore"):
        nees = np.einsum("ni,nij,nj->n", e, np.linalg.pinv(P), e)
    return {
        "err": float(np.mean(np.linalg.norm(e, axis=1))),
        "verr": float(np.mean(np.linalg.norm(ev, axis=1))),
        "nees": float(np.nanmean(nees)),
    }


def classify(rec, sensor, args) -> dict | None:
    """The cause of one recording's closest pass, or None if it stays ``args.close_m`` clear."""
    c = rec.channels
    dt = float(rec.meta["control_period_s"])
    active = np.asarray(rec.meta["obstacle_active"])[0]
    if not np.any(active):
        return None
    obs = c["obstacles"][:, 0][:, active]
    vel_true = c["c_vel_true"][:, 0][:, active]
    radius = np.asarray(rec.meta["obstacle_radius_m"])[0][active]
    pose = c["state"][:, 0, :3]
    robot_r = float(rec.meta["robot_radius_m"])
    gap = np.linalg.norm(obs - pose[:, None, :2], axis=2) - radius - robot_r  # (T, K)
    k_min, j = np.unravel_index(np.argmin(gap), gap.shape)
    clear = float(gap[k_min, j])
    if clear >= args.close_m:
        return None
    # the onset: the first tick of the run under close_m that holds the closest pass (at the
    # pass itself a disc inside the robot's rim has long stopped echoing)
    above = np.nonzero(gap[: k_min + 1, j] >= args.close_m)[0]
    k = int(above[-1]) + 1 if above.size else 0
    t = rec.t
    ids, tpos, tvel = c["track_id"][:, 0], c["track_pos"][:, 0], c["track_vel"][:, 0]
    since, cov = c["c_seen"][:, 0], c["c_cov"][:, 0]
    d = np.where(ids >= 0, np.linalg.norm(tpos - obs[:, j][:, None, :], axis=2), np.inf)
    slot = np.argmin(d, axis=1)
    dn = d[np.arange(d.shape[0]), slot]
    w3 = slice(max(0, k - round(args.untracked_s / dt)), k + 1)
    w2 = slice(max(0, k - round(args.window_s / dt)), k + 1)
    step = np.diff(pose[:, :2], axis=0, prepend=pose[:1, :2]) / dt
    travel = np.arctan2(step[:, 1], step[:, 0])
    k1 = max(0, k - round(1.0 / dt))
    rel = obs[:, j] - pose[:, :2]
    bearing = np.degrees(_wrap(np.arctan2(rel[:, 1], rel[:, 0]) - pose[:, 2]))
    bearing_travel = np.degrees(_wrap(np.arctan2(rel[:, 1], rel[:, 0]) - travel))
    robot_speed = float(np.mean(np.linalg.norm(step[w2], axis=1)))
    obs_speed = float(np.mean(np.linalg.norm(vel_true[w2, j], axis=1)))
    out = {
        "t": float(t[k]),
        "t_min": float(t[k_min]),
        "clear": clear,
        "radius": float(radius[j]),
        "bearing": float(bearing[k1]),
        "bearing_travel": float(bearing_travel[k1]),
        "sector": sector(float(bearing[k1])),
        "obs_speed": obs_speed,
        "robot_speed": robot_speed,
        "speed_at_onset": float(np.linalg.norm(step[k])),
    }
    if not np.any(dn[w3] <= args.match_m):
        cone = in_cone(pose[: k + 1], obs[: k + 1, j], float(radius[j]), *sensor)
        out |= {
            "cause": "untracked",
            "ever_cone": bool(cone.any()),
            "cone_3s": bool(cone[w3].any()),
        }
        out["sub"] = "seen in a cone" if out["ever_cone"] else "never in a cone"
        return out
    s = slot[k]
    if dn[k] > args.match_m or since[k, s] > args.stale_s:
        ended = dn[k] > args.match_m
        out |= {"cause": "lost", "sub": "ended" if ended else "coasting"}
        last = np.nonzero(dn[: k + 1] <= args.match_m)[0]
        out["since"] = float(t[k] - t[last[-1]]) if ended else float(since[k, s])
        return out
    m = np.nonzero(dn[w2] <= args.match_m)[0] + w2.start
    out |= _errors(tpos[m, slot[m]] - obs[m, j], tvel[m, slot[m]] - vel_true[m, j],
                   cov[m, slot[m], :2, :2])  # fmt: skip
    if out["err"] > args.err_m or out["verr"] > args.verr_m_s:
        out["cause"] = "wrong"
        out["sub"] = "position" if out["err"] > args.err_m else "velocity"
        return out
    return _planner(out, c["mode"][w2, 0], float(bearing_travel[w2.start]))


def _planner(out: dict, modes: np.ndarray, bearing_travel_deg: float) -> dict:
    """``out`` read as cause (d): the share of the window's ticks in each mode ``modes``, the
    obstacle faster than the robot, from behind (``bearing_travel_deg`` [deg] from the robot's
    direction of travel at the window's start beyond 90°), the robot standing at the onset."""
    count = Counter(int(x) for x in modes)
    out["modes"] = {MODES[i]: n / sum(count.values()) for i, n in count.items()}
    out["faster"] = out["obs_speed"] > out["robot_speed"]
    out["behind"] = abs(bearing_travel_deg) > 90.0
    out["cause"] = "planner"
    out["sub"] = ("from behind" if out["behind"] else "ahead") + (
        ", robot standing" if out["speed_at_onset"] < 0.03 else ""
    )
    return out


def _flagged(
    store: str, family: str, seed: int, runs: int, close_m: float, perception: str
) -> list[int]:
    """Episodes of ``family`` at ``seed`` (< runs) that the bench stores (comma-separated
    paths) have under ``close_m``."""
    found: set[int] = set()
    for path in store.split(","):
        with sqlite3.connect(path) as db:
            rows = db.execute(
                "select episode from runs where family=? and seed=? and perception=? and "
                "min_clearance_m < ? and episode < ?",
                (family, seed, perception, close_m, runs),
            ).fetchall()
        found |= {int(r[0]) for r in rows}
    return sorted(found)


def _describe(seed: int, ep: int, r: dict) -> str:
    """One line for an example episode."""
    line = (
        f"  seed {seed} ep {ep:>3}: t {r['t']:5.1f}-{r['t_min']:4.1f} s clear {r['clear']:+.3f} m r {r['radius']:.2f} m"
        f" bearing {r['bearing']:+5.0f} deg (travel {r['bearing_travel']:+5.0f})"
        f" v_obs {r['obs_speed']:.2f} v_robot {r['robot_speed']:.2f} m/s"
    )
    if r["cause"] == "untracked":
        line += f" cone ever {r['ever_cone']} in 3 s {r['cone_3s']}"
    elif r["cause"] == "lost":
        line += f" since {'matched' if r['sub'] == 'ended' else 'echo'} {r['since']:.2f} s"
    else:
        line += f" err {r['err']:.3f} m verr {r['verr']:.3f} m/s NEES {r['nees']:.1f}"
    if r["cause"] == "planner":
        modes = ", ".join(f"{k} {100 * v:.0f}%" for k, v in sorted(r["modes"].items()))
        line += f" modes {modes} at onset {r['speed_at_onset']:.2f} m/s"
    return line


def floor_log(family: str, seed: int, episodes: list[int], overrides: dict) -> None:
    """Print, for each of ``episodes``, the tracks the error floor widened (see the module's
    docstring)."""
    from mecanav.planning.avoidance import geometry as geo
    from mecanav.planning.avoidance import priority_active_error as pae

    log: list[tuple] = []
    original = pae.error_floor

    def logged(tracks, t_s, *a, **k):
        out = original(tracks, t_s, *a, **k)
        t = float(np.ravel(t_s)[0])
        speed = np.hypot(*np.moveaxis(tracks.velocity_m_s[0], -1, 0))
        sv = geo.velocity_std(tracks.covariance)[0]
        for s in np.nonzero((out[0] > 0) & (tracks.track_id[0] >= 0))[0]:
            log.append((t, int(tracks.track_id[0, s]), speed[s], sv[s], tracks.age_s[0, s],
                        tracks.n_readings[0, s], t - tracks.last_seen_s[0, s],
                        *tracks.position_m[0, s]))  # fmt: skip
        return out

    pae.error_floor = logged
    for ep in episodes:  # (one recorded episode at a time, not the hot path)
        log.clear()
        batch, sim = episode_batch(family, seed, [ep], "priority_active", overrides)
        rec = simulator.run(batch, sim, channels=("state", "obstacles", "track_id", "track_pos"))
        r = rec.world(0)
        ids, tpos = r.channels["track_id"][:, 0], r.channels["track_pos"][:, 0]
        pose, obs = r.channels["state"][:, 0, :2], r.channels["obstacles"][:, 0]
        rows = np.array(sorted(set(log)), dtype=float).reshape(-1, 9)
        print(f"\n{family} seed {seed} ep {ep}: ends {r.t[-1]:.1f} s at {pose[-1].round(2)}")
        for tid in np.unique(rows[:, 1]):
            m = rows[rows[:, 1] == tid]
            k, slot = np.nonzero(ids == tid)
            birth = tpos[k[0], slot[0]]
            at = np.searchsorted(r.t, m[:, 0]).clip(0, len(r.t) - 1)
            xy = m[:, 7:9]
            d_obs = np.nanmin(np.linalg.norm(obs[at] - xy[:, None], axis=2), axis=1)
            robot = np.linalg.norm(pose[at] - xy, axis=1)
            md = lambda a: float(np.median(a))  # noqa: E731
            print(f"  track {int(tid):3d}: {len(m):4d} ticks t {m[0, 0]:5.1f}-{m[-1, 0]:5.1f} s"
                  f" speed {md(m[:, 2]):.2f} (max {m[:, 2].max():.2f}) m/s sigma_v {md(m[:, 3]):.3f}"
                  f" age {md(m[:, 4]):.1f} s readings {int(m[:, 5].min())}-{int(m[:, 5].max())}"
                  f" since echo {md(m[:, 6]):.2f} (max {m[:, 6].max():.2f}) s"
                  f" from birth {md(np.linalg.norm(xy - birth, axis=1)):.2f} m"
                  f" to a disc {md(d_obs):.2f} m robot {robot.min():.2f} m")  # fmt: skip
    pae.error_floor = original


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="circle_crossing,multi,patrol,head_on")
    ap.add_argument("--seeds", default="100")
    ap.add_argument("--runs", type=int, default=200, help="episodes per family and seed")
    ap.add_argument("--chunk", type=int, default=25, help="episodes per recorded batch")
    ap.add_argument("--method", default="priority_active")
    ap.add_argument("--perception", default="kalman")
    ap.add_argument(
        "--store",
        default=None,
        help="re-run only these bench stores' close passes (comma-separated)",
    )
    ap.add_argument("--close-m", type=float, default=0.10)
    ap.add_argument("--match-m", type=float, default=0.6)
    ap.add_argument("--untracked-s", type=float, default=3.0)
    ap.add_argument("--window-s", type=float, default=2.0)
    ap.add_argument("--stale-s", type=float, default=0.5)
    ap.add_argument("--err-m", type=float, default=0.1)
    ap.add_argument("--verr-m-s", type=float, default=0.1)
    ap.add_argument("--examples", type=int, default=4)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--floor-episodes", default=None, help="log the error floor instead")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    if {0, 9, 500, 600} & set(seeds):
        sys.exit("use tuning seeds (not 0, 9, 500, 600)")
    if args.floor_episodes:
        episodes = [int(e) for e in args.floor_episodes.split(",")]
        floor_log(args.families, seeds[0], episodes, parse_overrides(args.sets))
        return
    _install_recording()
    overrides = parse_overrides(args.sets)
    found: dict[str, list[tuple[int, int, dict]]] = defaultdict(list)
    for family in args.families.split(","):
        for seed in seeds:  # (a loop over episodes' recordings, not the hot path)
            if args.store:
                todo = _flagged(args.store, family, seed, args.runs, args.close_m, args.perception)
            else:
                todo = list(range(args.runs))
            for i in range(0, len(todo), args.chunk):
                part = todo[i : i + args.chunk]
                batch, sim = episode_batch(
                    family, seed, part, args.method, overrides, args.perception
                )
                cfg = batch.sensor.config
                sensor = (batch.sensor.layout, math.radians(cfg.fov_deg), cfg.range_max_m)
                rec = simulator.run(batch, sim, channels=(*CHANNELS, "mode"))
                for w, ep in enumerate(part):
                    r = classify(rec.world(w), sensor, args)
                    if r is not None:
                        found[family].append((seed, ep, r))
        print(report(family, found[family], args), flush=True)
    print(summary(found, args))


def report(family: str, rows: list, args) -> str:
    """Counts of one family's close passes by cause and sub-cause, and examples."""
    out = [f"\n{family} ({args.perception}, seeds {args.seeds}, {args.runs} runs each):"]
    for cause in CAUSES:
        mine = [r for r in rows if r[2]["cause"] == cause]
        n_contact = sum(r[2]["clear"] < 0 for r in mine)
        subs = Counter(r[2]["sub"] for r in mine)
        sub = "; ".join(f"{k} {v}" for k, v in subs.most_common())
        where = Counter(r[2]["sector"] for r in mine if r[2]["clear"] < 0)
        at = ", ".join(f"{k} {v}" for k, v in where.most_common())
        out.append(f" {cause:<10} {len(mine):>4} close ({n_contact} contacts: {at})  {sub}")
        for seed, ep, r in sorted(mine, key=lambda x: x[2]["clear"])[: args.examples]:
            out.append(_describe(seed, ep, r))
    return "\n".join(out)


def summary(found: dict, args) -> str:
    """The table: per family and cause, contacts / close passes."""
    head = f"{'family':<16}" + "".join(f"{c:>14}" for c in CAUSES) + f"{'all':>14}"
    out = [f"\ncontacts / passes under {args.close_m} m by cause", head]
    for family, rows in found.items():
        cells = []
        for cause in (*CAUSES, None):
            mine = [r for r in rows if cause is None or r[2]["cause"] == cause]
            cells.append(f"{sum(r[2]['clear'] < 0 for r in mine)} / {len(mine)}")
        out.append(f"{family:<16}" + "".join(f"{x:>14}" for x in cells))
    return "\n".join(out)


if __name__ == "__main__":
    main()
