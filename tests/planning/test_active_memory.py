"""priority_active's memory of where standing tracks last stood (``stand_memory``)."""

from __future__ import annotations

import dataclasses

import numpy as np
from test_active_behind import _tracks
from test_active_clutter import BEFORE_LOOKS, _clearance, _clutter

from mecanav.perception.tracks import Tracks
from mecanav.planning.avoidance import stand_memory as mem
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.sensing.base import Readings
from mecanav.sensing.layout import SonarLayout

OPTS = ActiveOptions()
HALF_FOV = np.deg2rad(7.5)


def _step(m, tracks, t_s, readings=None):
    pose = np.array([[0.0, 0.0, 0.0]])
    return mem.memory_step(m, tracks, t_s, pose, readings, None, HALF_FOV, 3.0, 0.15, OPTS)


def _gone(tracks):
    return dataclasses.replace(tracks, track_id=np.full(tracks.track_id.shape, -1))


def _one_sonar(range_m: float) -> Readings:
    """One sonar at the robot's centre pointing along +x, fired, hearing ``range_m``."""
    layout = SonarLayout(mount_angle_rad=(0.0,), pointing_angle_rad=(0.0,), mount_radius_m=0.0)
    return Readings(np.array([[range_m]]), np.array([[True]]), layout)


def test_a_standing_track_that_goes_is_remembered_where_it_stood() -> None:
    standing = _tracks([(1.0, 0.5)], [(0.0, 0.0)])
    m = _step(mem.memory_init(1, 1), standing, 1.0)
    assert m.stand_id[0, 0] == 0 and not (m.until_s > 1.0).any()
    m = _step(m, _gone(standing), 1.1)
    assert m.until_s[0, 0] == 1.1 + OPTS.lost_hold_s
    np.testing.assert_allclose(m.disc_xy[0, 0], [1.0, 0.5])
    shown = mem.with_remembered(_gone(standing), m, 1.1)
    assert shown.capacity == 2 and shown.valid[0].tolist() == [False, True]
    np.testing.assert_allclose(shown.position_m[0, 1], [1.0, 0.5])
    assert shown.speed_m_s[0, 1] == 0.0 and shown.n_readings[0, 1] >= OPTS.min_track_readings
    # forgotten after lost_hold_s
    m = _step(m, _gone(standing), 1.1 + OPTS.lost_hold_s + 0.05)
    assert not (m.until_s > 0.0).any()


def test_a_track_that_drifts_off_leaves_its_standing_place() -> None:
    m = _step(mem.memory_init(1, 1), _tracks([(1.0, 0.5)], [(0.0, 0.0)]), 1.0)
    m = _step(m, _tracks([(1.2, 0.6)], [(0.9, 0.6)]), 1.1)  # a false speed
    assert m.until_s[0, 0] > 1.1 and m.stand_id[0, 0] == -1
    np.testing.assert_allclose(m.disc_xy[0, 0], [1.0, 0.5])


def test_moving_or_young_tracks_are_not_kept() -> None:
    m = _step(mem.memory_init(1, 2), _tracks([(1.0, 0.5), (2.0, 0.0)], [(0.3, 0.0), (0, 0)]), 1)
    young = dataclasses.replace(
        _tracks([(1.0, 0.5)], [(0.0, 0.0)]), age_s=np.array([[0.2]]), n_readings=np.array([[3]])
    )
    assert m.stand_id[0].tolist() == [-1, 1]
    m2 = _step(mem.memory_init(1, 1), young, 1.0)
    assert m2.stand_id[0, 0] == -1


def test_a_cone_that_sees_past_the_place_forgets_it() -> None:
    standing = _tracks([(1.0, 0.0)], [(0.0, 0.0)])
    m = _step(mem.memory_init(1, 1), standing, 1.0)
    m = _step(m, _gone(standing), 1.1)
    # an echo at the disc's surface keeps it; one well beyond it, or silence, on
    # lost_see_readings readings forgets it; an echo from it in between starts the count again
    kept = _step(m, _gone(standing), 1.2, _one_sonar(0.85))
    assert kept.until_s[0, 0] > 1.2
    for heard in (2.0, np.nan):
        once = _step(m, _gone(standing), 1.2, _one_sonar(heard))
        assert once.until_s[0, 0] > 1.2 and once.seen_free[0, 0] == 1
        again = _step(once, _gone(standing), 1.3, _one_sonar(0.85))
        assert again.until_s[0, 0] > 1.3 and again.seen_free[0, 0] == 0
        gone = _step(once, _gone(standing), 1.3, _one_sonar(heard))
        assert not (gone.until_s > 0.0).any()


def test_clutter_contacts_with_lost_tracks_are_gone() -> None:
    # tuning seed 300 episodes 9 and 146: a 0.05 m and a 0.08 m disc whose kalman tracks
    # went (9: expired unseen at 22.6 s, the contact at 24.0 s) or drifted off with a false
    # speed (146: 0.31 m off at 0.2 m/s) while the robot avoided into them; remembered
    # where they stood, both are passed with the planner's clearance
    # (the error floor for moving tracks off, as when these cases were read: with it both
    # pass without the memory too, 0.122 m measured for each)
    cases = [(300, 9), (300, 146)]
    no_floor = {"track_error_m": 0.0, "track_error_rate_m_s": 0.0, **BEFORE_LOOKS}
    rec, scenarios = _clutter(cases, no_floor)
    assert rec.reached_goal.all()
    assert (_clearance(rec, scenarios) >= 0.10).all()
    rec_off, scenarios_off = _clutter(cases, {"lost_hold_s": 0.0, **no_floor})
    assert (_clearance(rec_off, scenarios_off) < 0.0).all()


def test_a_track_at_a_standing_place_is_no_overtaker() -> None:
    # track 0 stands at (1, 0.5) and is kept; track 1 is remembered at (3, 0) after it went
    standing = _tracks([(1.0, 0.5), (3.0, 0.0)], [(0.0, 0.0), (0.0, 0.0)])
    m = _step(mem.memory_init(1, 2), standing, 1.0)
    only_first = dataclasses.replace(standing, track_id=np.array([[0, -1]]))
    m = _step(m, only_first, 1.1)
    assert m.until_s[0, 1] > 1.1 and m.stand_id[0].tolist() == [0, -1]
    # new fast tracks: on the kept place, on the remembered one, and 1 m from both
    fast = _tracks([(1.1, 0.5), (3.2, 0.1), (2.0, -1.0)], [(0.5, 0.0)] * 3)
    fast = dataclasses.replace(fast, track_id=np.array([[5, 6, 7]]))
    at = mem.at_standing_place(fast, mem.memory_init(1, 3), 1.1, 0.15, 0.1)
    assert not at.any()  # nothing kept, nothing remembered
    padded = dataclasses.replace(
        m,
        **{f: np.concatenate([getattr(m, f), getattr(mem.memory_init(1, 1), f)], axis=1)
           for f in ("stand_id", "stand_xy", "stand_r", "disc_xy", "disc_r", "until_s",
                     "seen_free")},
    )  # fmt: skip
    at = mem.at_standing_place(fast, padded, 1.1, 0.15, 0.1)
    assert at[0].tolist() == [True, True, False]
    # a standing track is never "at" its own place
    assert not mem.at_standing_place(only_first, m, 1.1, 0.15, 0.1)[0, 0]


def _row(obj, i: int):
    """World ``i`` of a batch dataclass (every array's leading axis cut to [i])."""
    return dataclasses.replace(
        obj, **{f.name: getattr(obj, f.name)[i : i + 1] for f in dataclasses.fields(obj)}
    )


def test_each_world_remembers_on_its_own() -> None:
    # three worlds; in world 1 track 1 goes and a fast track comes to its place
    one = _tracks([(1.0, 0.5), (3.0, 0.0)], [(0.0, 0.0), (0.0, 0.0)])
    one = dataclasses.replace(one, radius_m=np.array([[0.2, 0.3]]))
    batch = Tracks(
        **{f.name: np.concatenate([getattr(one, f.name)] * 3) for f in dataclasses.fields(one)}
    )
    pose = np.zeros((3, 3))

    def step(m, tracks, t_s):
        return mem.memory_step(m, tracks, t_s, pose[: tracks.n_worlds], None, None, HALF_FOV,
                               3.0, 0.15, OPTS)  # fmt: skip

    m = step(mem.memory_init(3, 2), batch, 1.0)
    ids = batch.track_id.copy()
    ids[1, 1] = 7
    vel = batch.velocity_m_s.copy()
    vel[1, 1] = (0.5, 0.0)
    later = dataclasses.replace(batch, track_id=ids, velocity_m_s=vel)
    m = step(m, later, 1.1)
    assert (m.until_s > 1.1).tolist() == [[False, False], [False, True], [False, False]]
    at = mem.at_standing_place(later, m, 1.1, 0.15, 0.1)
    assert at.tolist() == [[False, False], [False, True], [False, False]]
    for w in range(3):
        alone = step(step(mem.memory_init(1, 2), _row(batch, w), 1.0), _row(later, w), 1.1)
        assert (alone.until_s == m.until_s[w : w + 1]).all()
        at_w = mem.at_standing_place(_row(later, w), alone, 1.1, 0.15, 0.1)
        assert (at_w == at[w : w + 1]).all()
