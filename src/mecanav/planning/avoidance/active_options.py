"""Options of ``priority_active`` (planning/avoidance/priority_active.py).

``priority_active`` is ``priority_predictive`` plus what it knows it has not seen: a record of
free space over bearing sectors, a heading scan that turns the sonars into the sectors no cone
covers, and a path speed limited to what the stale sectors ahead leave verified (in every
world, or only in those with a sensor the health monitor holds failed).
"""

from __future__ import annotations

from dataclasses import dataclass

from mecanav.bounds import bounded, check_bounds
from mecanav.planning.avoidance.neighbours import TRACK_RADII
from mecanav.planning.avoidance.priority_options import PredictiveOptions

SCAN_TRIGGERS = ("always", "stale", "off")
STALL_SIDES = ("alternate", "cluster")
REVERSE_FRAMES = ("robot", "world")
UNCERTAIN_TRACKS = ("all", "moving", "split")
ERROR_TRACKS = ("all", "moving")


@dataclass(frozen=True)
class ActiveOptions(PredictiveOptions):
    """``priority_predictive``'s options and those of the visibility record, scan and speed."""

    static_speed_m_s: float = bounded(0.1, "[0, 10]", "m/s")
    """Tracks estimated slower than this are predicted to stand still [m/s]. Higher than
    ``priority_predictive``'s 0.05: a disc of another size than the tracker's assumed radius,
    seen from a moving robot, echoes from a point that slides over its surface, and its track
    takes up that slide as a velocity (static discs' tracks near the robot are estimated at
    0.16 m/s or more half of the time). Not higher: 0.15 m/s passed a little more clutter but
    made the paper's Example 1 take a slow obstacle for a standing one (see
    docs/methods/priority_active.md)."""
    max_offset_m: float = bounded(2.5, "(0, 100]", "m")
    """Farthest the robot may move sideways from its path [m]: room to go round a cluster on
    its far side (a 0.5 m disc 1 m from the path asks for 1 + 0.5 + R + clearance = 1.85 m)."""
    sectors: int = bounded(48, "[8, 720]")
    """Number of world-frame bearing sectors of the visibility record [-]."""
    start_free_m: float = bounded(1.5, "[0, 100]", "m")
    """Free space taken as verified all round at the start (the robot was placed there), so
    that it does not have to look round before it sets off [m]."""
    unseen_speed_m_s: float = bounded(0.8, "[0, 10]", "m/s")
    """Speed at which an unseen obstacle may close in: verified free space shrinks at this
    rate (plus the robot's own motion toward it) until it is looked at again [m/s]. Above
    the speed of the fastest obstacle expected (twice the robot's path speed in the
    benchmark's families), so that a faster one is not hidden in a sector taken as free."""
    scan_trigger: str = "stale"
    """"always": scan all the time; "stale": scan while some sector within scan_window_deg of
    the direction of travel has less than stale_distance_m verified free; "off": never."""
    scan_amplitude_deg: float = bounded(30.0, "[0, 90]", "deg")
    """Amplitude of the heading oscillation about the path's heading [deg]."""
    scan_period_s: float = bounded(4.0, "[0.5, 60]", "s")
    """Period of the heading oscillation [s]."""
    scan_window_deg: float = bounded(100.0, "[0, 180]", "deg")
    """Half-angle around the direction of travel whose sectors the "stale" trigger watches
    [deg]."""
    stale_distance_m: float = bounded(1.5, "[0, 100]", "m")
    """A sector with less verified free space than this counts as stale [m]."""
    speed_limit: bool = False
    """Limit the speed so that the robot can stop within the distance verified free ahead
    (off by default: on the tuning seeds it cost more time and contacts with obstacles that
    overtake or meet a slowed robot than it saved; see docs/methods/priority_active.md)."""
    failed_scan: bool = True
    """While the health monitor holds any of a world's sensors failed, scan all the time in
    that world, whatever scan_trigger says (its record is missing a cone's worth of looks)."""
    failed_speed_limit: bool = True
    """While the health monitor holds any of a world's sensors failed, limit that world's speed
    as speed_limit does (the other worlds keep their speed unless speed_limit is on)."""
    brake_m_s2: float = bounded(0.8, "(0, 100]", "m/s^2")
    """Deceleration the speed limit counts on; the smaller of this and the dynamics' own
    (wheel stall torque over the translational inertia) is used [m/s²]."""
    min_speed_fraction: float = bounded(0.5, "[0, 1]")
    """Slowest the speed limit lets the path speed fall, as a fraction of the nominal speed
    (the robot keeps creeping and scanning rather than freeze) [-]."""
    lookahead_m: float = bounded(3.0, "(0, 100]", "m")
    """Farthest distance ahead the speed limit looks at [m]."""
    echo_known_s: float = bounded(1.0, "[0, 60]", "s")
    """For this long after a sector's latest echo, what is there counts as known (the avoidance
    keeps clear of it) and the sector does not limit the speed [s]."""

    stall_time_s: float = bounded(8.0, "(0, 3600]", "s")
    """Time without progress along the path (while not tracking) after which a world counts
    as stalled and changes strategy [s]."""
    stall_progress_s: float = bounded(0.5, "(0, 3600]", "s")
    """Progress along the path, in path time, that counts as a real gain [s]."""
    stall_recovery_s: float = bounded(8.0, "(0, 3600]", "s")
    """How long a stalled world decides with the wider room of stall_offset_m [s]."""
    stall_offset_m: float = bounded(3.5, "(0, 100]", "m")
    """Farthest sideways offset from the path while recovering from a stall (so that the robot
    can go round a whole cluster, on either side) [m]."""
    stall_horizon_s: float = bounded(0.0, "[0, 60]", "s")
    """Prediction horizon of the stall recovery's feasibility check [s] (0: ``horizon_s``)."""
    stall_sides: str = "cluster"
    """Side of a world's later stalls: "alternate", the other side of the previous stall's;
    "cluster", the side the tracks ahead then call for, as for the first."""
    cluster_ahead_m: float = bounded(3.0, "(0, 100]", "m")
    """Tracks up to this far ahead along the path count as the cluster a stall's side is
    chosen for [m]."""
    backoff_s: float = bounded(0.0, "[0, 3600]", "s")
    """How long a recovery first backs off along the path before it passes on its side [s]
    (0, the default: it passes at once; the sonars do not see behind the robot, and on the
    tuning seeds backing off for 1-2 s did not raise the success)."""

    rear_look: bool = True
    """Turn the heading now and then so that a side sonar looks straight back (see
    :mod:`behind`)."""
    rear_window_deg: float = bounded(10.0, "[0, 90]", "deg")
    """Half-angle around straight back whose sectors the rear look watches [deg]."""
    rear_need_m: float = bounded(2.5, "[0, 100]", "m")
    """A rear sector with less verified free space than this (and no fresh echo) is stale [m]."""
    rear_stale_s: float = bounded(2.0, "[0, 3600]", "s")
    """How long the rear sectors stay stale before a look begins [s]."""
    rear_look_deg: float = bounded(90.0, "[0, 180]", "deg")
    """How far the heading turns off the path's heading for a look [deg]."""
    rear_turn_s: float = bounded(2.0, "(0, 60]", "s")
    """Time to turn to the look's heading, and back [s]."""
    rear_hold_s: float = bounded(0.5, "[0, 3600]", "s")
    """Shortest time a look holds its heading before it may turn back [s]."""
    rear_clear_m: float = bounded(0.0, "[0, 100]", "m")
    """A look neither begins nor goes on (unless the robot gives way) while a track's surface or
    a fresh echo lies ahead within this distance of the robot's rim, where it would turn the
    forward sonars away from what the robot is about to pass [m] (0, the default: no such
    condition; 0.75 and 1.5 m did not raise the success in static_clutter on the tuning seeds,
    see docs/methods/priority_active.md)."""
    give_way: bool = True
    """Give way sideways to a track that closes in from behind on a line that meets the
    robot (see :mod:`behind`)."""
    give_way_horizon_s: float = bounded(8.0, "(0, 3600]", "s")
    """A track due to reach the robot's safety distance within this long is given way to [s]."""
    give_way_closing_m_s: float = bounded(0.03, "[0, 10]", "m/s")
    """Least speed along the path above the robot's at which a track counts as closing in
    [m/s]."""
    give_way_min_readings: int = bounded(5, "[1, 100000]")
    """Readings a track needs before it can make the robot give way [-] (with an age of
    ``min_track_age_s`` and a speed above ``static_speed_m_s`` and twice its velocity's
    standard deviation)."""
    give_way_max_speed_m_s: float = bounded(1.5, "(0, 100]", "m/s")
    """A track estimated faster than this is taken for a tracker's artefact, not given way
    to [m/s]."""
    give_way_range_m: float = bounded(6.0, "(0, 100]", "m")
    """Farthest behind the robot a track is watched [m]."""
    give_way_margin_m: float = bounded(0.1, "[0, 10]", "m")
    """Lateral separation kept from the overtaker's line beyond the safety distance [m]."""
    give_way_hold_s: float = bounded(1.0, "[0, 3600]", "s")
    """Shortest time giving way goes on after the latest threat or track alongside [s]."""
    give_way_pass_max_s: float = bounded(20.0, "[0, 3600]", "s")
    """Longest time giving way goes on, after the latest threat or track alongside, for that
    track's predicted pass (its track may be lost while it goes by) [s]."""
    lost_hold_s: float = bounded(8.0, "[0, 3600]", "s")
    """How long the place a standing track last stood at is kept as a standing disc once the
    track is gone or moves off it, unless a sonar sees it free first [s] (0: never; see
    planning/avoidance/stand_memory.py)."""
    lost_min_readings: int = bounded(10, "[1, 100000]")
    """Readings a standing track needs before its place is kept [-]."""
    lost_min_age_s: float = bounded(2.0, "[0, 3600]", "s")
    """Age a standing track needs before its place is kept [s]."""
    lost_see_m: float = bounded(0.1, "[0, 10]", "m")
    """A cone on a remembered disc sees it free when it hears nothing before the disc's surface
    plus this [m]."""
    lost_near_m: float = bounded(0.1, "[-1, 10]", "m")
    """A track whose disc comes within this of a remembered disc or of another track's
    standing place is not taken for an overtaker (giving way) [m] (negative: every track
    may be)."""
    lost_see_readings: int = bounded(2, "[1, 100000]")
    """Readings in a row that must see a remembered disc free before it is forgotten (one
    silence may be a dropout) [-]."""

    side_hold_m: float = bounded(0.1, "[0, 10]", "m")
    """A world avoiding a standing track (or a young one) whose centre lies less than this from
    the path, and already this far out from the path on the side it chose, keeps passing it on
    that side: a re-estimate of the centre that crosses the path line does not turn the robot
    back across the obstacle's way [m] (0: the side follows every estimate, as
    ``priority_predictive``)."""

    cross_speed_m_s: float = bounded(0.0, "[0, 10]", "m/s")
    """A moving track coming against the path's direction whose velocity across the path is
    slower than this has its priority order chosen from the side of the path its centre lies
    on, as a standing track's (with ``side_hold_m``); its predicted motion is checked as before
    [m/s]. A disc coming head on has a crossing velocity of noise whose sign flips, and with it
    the side to pass on (0, the default: the sign of any crossing velocity decides, as
    ``priority_predictive``; 0.1 m/s helps head-on encounters and costs oblique and
    static-clutter ones, docs/methods/priority_active.md)."""

    reverse_range_m: float = bounded(0.0, "[0, 100]", "m")
    """A moving track whose surface lies within this distance of the robot's rim and that moves
    away from the robot is predicted standing where it is, grown by ``reverse_lag_s`` of its
    speed: a disc seen moving may turn round (a patrol at the end of its beat), and its track
    shows the turn late (:mod:`priority_active_reverse`) [m] (0, the default: tracks are
    predicted at their velocity, as ``priority_predictive``; 1 m removed 4 of 18 `patrol`
    contacts on the tuning seeds, added 2 on seed 500 and changed the paper's Example 1, see
    docs/methods/priority_active.md)."""
    reverse_opening_m_s: float = bounded(0.05, "[0, 10]", "m/s")
    """Least speed, relative to the robot and along the line from it, at which a track counts
    as moving away from it for ``reverse_range_m`` [m/s] (a disc keeping pace beside the robot
    is not held)."""
    reverse_frame: str = "robot"
    """Velocity a track's moving away is judged by for ``reverse_range_m``: "robot", relative to
    the robot's; "world", the track's own."""
    reverse_lag_s: float = bounded(1.0, "[0, 60]", "s")
    """How long a held track's disc may come back before its track shows the turn: its radius
    grows by its speed times this [s]."""

    goal_approach: bool = False
    """Once the progress has reached the path's end while the robot does not track it (a
    detour that ends out on one side), lead the reference to the goal by the first free
    direction of a fan about the direction to it, rather than by the sideways way back alone
    (see planning/avoidance/priority_active_goal.py). Off by default: it passed more of
    `static_clutter` but made more contacts in `multi` (docs/methods/priority_active.md)."""
    goal_fan_deg: float = bounded(22.5, "(0, 90]", "deg")
    """Step between the directions of the way to the goal's fan [deg]."""
    goal_moving_range_m: float = bounded(0.0, "[0, 100]", "m")
    """The way to the goal neither begins nor goes on while a moving track's surface lies
    within this distance of the robot's rim (the priority planner decides then) [m] (0, the
    default: no such condition; 2 m took `multi`'s runs under 0.10 m from 30 to 27 on seed
    100 and lost two of the clutter cases the way to the goal passes, to false-speed tracks
    of standing discs; see docs/methods/priority_active.md)."""

    track_radius: str = "reported"
    """"reported": each track's safety distance is robot radius + the radius the tracker reports
    for it (``Tracks.radius_m``: the kalman tracker's size estimate, the oracle's truth) +
    clearance; "assumed": every track has ``obstacle_radius_m``, as ``priority_predictive``."""

    uncertainty_sigma: float = bounded(0.0, "[0, 10]")
    """Each track's disc grows by this many standard deviations of its position (plus
    ``uncertainty_horizon_s`` of its velocity's, for the tracks ``uncertainty_tracks`` says),
    less ``uncertainty_floor_m``, up to ``uncertainty_max_m``: a coasting track, whose
    covariance grows, widens instead of drifting off its disc unnoticed
    (planning/avoidance/priority_active_margin.py) [-] (0, the default: no such margin. 2
    with a 1 s horizon on all tracks took the runs with contact of obstacles no faster than
    the robot from 139 to 65 in 2000 on seed 500 but widened the paper's Example 2 detour past
    its figure; with ``uncertainty_tracks`` "split" and ``uncertainty_moving_k`` 4 the paper's
    examples stay within and seed 100's runs with contact go from 21 to 13 in 400, but
    ``static_clutter`` makes more contacts: docs/methods/priority_active.md)."""
    uncertainty_horizon_s: float = bounded(1.0, "[0, 60]", "s")
    """How long a track's velocity standard deviation counts for in its margin [s]."""
    uncertainty_floor_m: float = bounded(0.0, "[0, 10]", "m")
    """The part of a track's combined standard deviation that adds no margin [m]."""
    uncertainty_max_m: float = bounded(0.3, "[0, 10]", "m")
    """Largest margin a track's uncertainty adds to its disc's radius [m]."""
    uncertainty_tracks: str = "all"
    """The tracks the margin widens: "all", every one by its position and velocity; "moving",
    only those the planner predicts moving
    (speed at least ``static_speed_m_s`` and ``uncertainty_moving_k`` times its velocity's
    standard deviation); "split", the moving ones by position and velocity, the others by
    their position's standard deviation alone (a standing disc's velocity error is no
    position error)."""
    uncertainty_standing_horizon_s: float = bounded(0.0, "[0, 60]", "s")
    """With ``uncertainty_tracks`` "split", how long a standing track's velocity standard
    deviation counts for in its margin [s] (0: its position's alone)."""
    uncertainty_moving_k: float = bounded(2.0, "[0, 100]")
    """A track counts as moving for ``uncertainty_tracks`` "moving" and "split" when its speed
    is at least this many of its velocity's RMS standard deviations (and ``static_speed_m_s``)
    [-]."""

    track_error_m: float = bounded(0.1, "[0, 10]", "m")
    """Each moving Kalman track's disc grows by this much, plus ``track_error_rate_m_s`` per
    second since its latest echo, up to ``track_error_max_m``: an error floor measured on the
    tracks (about 0.1 m off where their covariance says 0.02 m, and farther the longer they
    coast), not drawn from the covariance (planning/avoidance/priority_active_error.py) [m]
    (0 with a rate of 0: no such margin. 0.1 m, 0.1 m/s and ``track_error_moving_k`` 3 took
    the runs with contact of obstacles no faster than the robot on tuning seeds 100 and 200
    from 89 to 60 in 1600 and kept the paper's examples within their figures:
    docs/methods/priority_active.md)."""
    track_error_rate_m_s: float = bounded(0.1, "[0, 10]", "m/s")
    """How fast a moving track's margin grows with the time since its latest echo [m/s]."""
    track_error_max_m: float = bounded(0.3, "[0, 10]", "m")
    """Largest margin the error floor adds to a track's disc [m]."""
    track_error_tracks: str = "moving"
    """The tracks the error floor widens: "moving", those the planner predicts moving (speed
    at least ``static_speed_m_s`` and ``track_error_moving_k`` times its velocity's RMS
    standard deviation); "all", every Kalman track."""
    track_error_moving_k: float = bounded(3.0, "[0, 100]")
    """A track counts as moving for the error floor when its speed is at least this many of
    its velocity's RMS standard deviations (and ``static_speed_m_s``) [-] (a standing disc's
    track with a false speed has a loose velocity)."""
    track_error_max_speed_m_s: float = bounded(10.0, "[0, 100]", "m/s")
    """... and at most this fast [m/s]: in static clutter the standing discs' tracks the
    tracker believes moving mostly read 0.5-2.5 m/s (an echo of the next disc taken for the
    same one), faster than the benchmark's moving discs (10: no such limit)."""
    track_error_hold_s: float = bounded(0.0, "[0, 60]", "s")
    """... and surely moving tick after tick for at least this long [s] (its slot holding the
    same track): a standing disc's false speed in clutter mostly lasts less (0: no such
    condition)."""
    track_error_standing_m: float = bounded(0.1, "[-1, 10]", "m")
    """... and not within this of a remembered standing disc or another track's standing
    place (the stand memory's test for giving way, ``lost_near_m``): there it is likely that
    disc's echo with a false speed [m] (negative: no such condition; 0.1 m kept
    ``static_clutter``'s contacts at main's on tuning seeds 100-400 where the floor without
    it lost successes, and most of the floor's gain in the moving families:
    docs/methods/priority_active.md)."""
    track_error_stale_s: float = bounded(100.0, "[0, 1000]", "s")
    """... and not coasting: its latest echo at most this long ago [s] (a standing disc's
    track with a false speed that lost its echoes runs off through the clutter; 100: no such
    limit)."""
    track_path_fraction: float = bounded(0.0, "[0, 10]")
    """... and moving on its own path: its centre moved at least this fraction of its present
    speed times the time over the last ``track_path_s`` (planning/avoidance/track_path.py; a
    standing disc's track with a false speed mostly stays where its echoes pull it) [-] (0:
    no such condition)."""
    track_path_s: float = bounded(2.0, "(0, 30]", "s")
    """How far back the moving test on the track's path looks [s]."""
    track_path_min_s: float = bounded(0.5, "[0, 30]", "s")
    """A track followed in its slot for less than this does not move on its path [s]."""
    track_path_gate: bool = True
    """With ``track_path_fraction`` > 0, a track that does not move on its path gets no floor
    (False: ``track_error_m``'s, and only the tracks that do get ``track_error_path_m``)."""
    track_error_near_m: float = bounded(0.0, "[0, 10]", "m")
    """The error floor and the covariance margin in full only for tracks whose disc lies
    within this of the robot's rim, fading to none at twice that [m] (0: everywhere)."""
    track_error_behind_m: float = bounded(0.0, "[0, 10]", "m")
    """The error floor of a track whose centre lies beyond ``track_error_behind_deg`` of the
    robot's heading starts this much higher [m]: no cone sees it there (0: no such raise)."""
    track_error_behind_deg: float = bounded(97.5, "[0, 180]", "deg")
    """Bearing from the heading beyond which a track is behind every cone [deg] (the paper's
    side cones reach 97.5°)."""
    uncertainty_behind: bool = False
    """Item 13's covariance margin (``uncertainty_sigma`` > 0) only for the tracks behind
    every cone (beyond ``track_error_behind_deg`` of the heading), where
    a track coasts and its covariance grows, and, as the error floor, not for a track at a
    standing disc's place (``track_error_standing_m``) (False: every track the margin's
    options name)."""
    track_error_path_m: float = bounded(0.0, "[0, 10]", "m")
    """With ``track_path_fraction`` > 0, the error floor of a track that moves on its path
    starts from this instead of ``track_error_m`` where larger [m] (0: ``track_error_m``)."""
    # item 17: looking at a track (planning/avoidance/track_look.py)
    look_track: bool = True
    """Turn the heading so that a cone covers the nearest moving track that no cone sees (by
    default behind every cone, ``look_track_min_bearing_deg``), while the base keeps
    translating (False: off). On by default with the ghosts of item 16: together they cut
    the runs with contact and the close passes of the moving families on the tuning seeds
    (docs/methods/priority_active.md, "Looking at a track")."""
    look_track_range_m: float = bounded(1.5, "(0, 10]", "m")
    """A moving track is looked at when its disc comes within this of the robot's rim within
    ``look_track_horizon_s`` at its present closing speed [m]."""
    look_track_horizon_s: float = bounded(1.0, "[0, 10]", "s")
    """How far ahead the closing speed counts toward ``look_track_range_m`` [s]."""
    look_track_after_s: float = bounded(0.0, "[0, 10]", "s")
    """A track is looked at only once it has had no echo for this long [s] (0: as soon as it
    lies outside every cone)."""
    look_track_max_deg: float = bounded(75.0, "[0, 180]", "deg")
    """Farthest the look turns the heading from the path's heading [deg]."""
    look_track_rate_deg_s: float = bounded(60.0, "(0, 720]", "deg/s")
    """Fastest turn of the look [deg/s] (it shares the wheels' speed with the translation)."""
    look_track_accel_deg_s2: float = bounded(240.0, "(0, 10000]", "deg/s²")
    """Largest change of the look's turn rate [deg/s²]."""
    look_track_tau_s: float = bounded(0.25, "(0, 10]", "s")
    """Time constant with which the look closes on the heading that covers the track [s]."""
    look_track_hold_s: float = bounded(1.0, "(0, 60]", "s")
    """How long a look holds the heading it aimed at [s]."""
    look_track_rest_s: float = bounded(1.0, "[0, 60]", "s")
    """Time after a look before the next may begin [s]."""
    look_track_min_bearing_deg: float = bounded(97.5, "[0, 180]", "deg")
    """Only tracks at least this far off the heading are looked at [deg] (97.5: only those
    behind every cone; 0: any outside the cones, which costs contacts: a look toward a wrong
    track in a gap ahead turns the cone off its disc)."""
    look_track_follow: bool = False
    """The look keeps its cone on the track's present bearing (False: it holds the heading
    it aimed at when it began; silence from the cone may push a wrong track's estimate
    away, and a look that follows it then turns the cone off the disc)."""
    look_track_scan: bool = True
    """The heading scan goes on during a look (the two offsets add; False: it fades out,
    which costs more than the look gains)."""
    look_track_min_gap_m: float = bounded(0.4, "[0, 10]", "m")
    """No look begins at a track due nearer than this to the rim [m]: there the avoidance
    already acts on it, and turning the cones may lose it."""

    # item 16: a memory of moving tracks that ended (planning/avoidance/move_memory.py)
    ghost_hold_s: float = bounded(6.0, "[0, 60]", "s")
    """How long a surely moving track that is gone from its slot while its disc, extrapolated
    at its last velocity, lies within ``ghost_range_m`` of the robot's rim is kept as a
    *ghost*: one more moving track, its centre extrapolated at that velocity, unless a live
    track comes near it or the sonars see its place free first [s] (0: never; see
    planning/avoidance/move_memory.py and docs/methods/priority_active.md)."""
    ghost_range_m: float = bounded(2.0, "[0, 100]", "m")
    """A track that ends becomes a ghost only if its extrapolated disc's surface lies within
    this of the robot's rim [m]."""
    ghost_grow_m_s: float = bounded(0.1, "[0, 10]", "m/s")
    """How fast a ghost's radius grows with the time since its track ended [m/s]."""
    ghost_grow_max_m: float = bounded(0.3, "[0, 10]", "m")
    """Largest growth of a ghost's radius [m]."""
    ghost_moving_k: float = bounded(2.0, "[0, 100]")
    """A track's state is kept for a ghost while its speed is at least ``static_speed_m_s``
    and this many of its velocity's RMS standard deviations (the planner's own moving test
    at 2) [-]."""
    ghost_min_readings: int = bounded(5, "[1, 100000]")
    """Readings a moving track needs before its state is kept [-]."""
    ghost_min_age_s: float = bounded(1.0, "[0, 3600]", "s")
    """Age a moving track needs before its state is kept [s]."""
    ghost_near_m: float = bounded(0.5, "[0, 100]", "m")
    """A ghost is forgotten once the centre of a live track at least ``ghost_min_age_s`` old
    and with ``ghost_min_readings`` readings lies within this of its centre (the disc has a
    track again; a younger one may be a stray echo's and go again) [m]."""
    ghost_near_speed_m_s: float = bounded(0.15, "[0, 100]", "m/s")
    """... and whose velocity lies within this of the ghost's: the survivor of a merge that
    moves otherwise is another disc's, and the ghost stays [m/s] (10: any velocity)."""
    ghost_standing_m: float = bounded(-1.0, "[-1, 10]", "m")
    """A track whose disc comes within this of a remembered standing disc or of another
    track's standing place (the stand memory's test, as ``track_error_standing_m``) is not
    kept for a ghost: it is likely that standing disc's echo with a false speed [m]
    (negative: no such condition)."""
    # item 18: the stall recovery's side by where the moving tracks will be
    stall_side_predict_s: float = bounded(0.0, "[0, 60]", "s")
    """The stall recovery picks its side with each moving track's lateral position taken
    over the time until the robot reaches it, up to this long ahead, so that it passes
    behind a crossing disc rather than ahead of it (planning/avoidance/detour.py,
    ``predicted_side``) [s] (0: the tracks' present positions, ``cluster_side``)."""
    stall_side_moving_k: float = bounded(0.0, "[0, 100]")
    """With ``stall_side_predict_s`` > 0, the tracks not surely moving (slower than
    ``static_speed_m_s`` or than this many times their velocity's RMS standard deviation)
    also make one block no free lane crosses, as item 4's cluster (standing clutter) [-]
    (0: every track its own band)."""
    stall_side_standing: bool = True
    """With ``stall_side_predict_s`` > 0, that side rule decides also where a track of the
    cluster is slower than ``static_speed_m_s`` (False: such a cluster, a standing or a
    remembered disc in it, keeps item 4's rule)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.track_radius not in TRACK_RADII:
            raise ValueError(
                f"track_radius: must be one of {', '.join(TRACK_RADII)} (got {self.track_radius!r})"
            )
        if self.scan_trigger not in SCAN_TRIGGERS:
            raise ValueError(
                f"scan_trigger: must be one of {', '.join(SCAN_TRIGGERS)} "
                f"(got {self.scan_trigger!r})"
            )
        if self.reverse_frame not in REVERSE_FRAMES:
            raise ValueError(
                f"reverse_frame: must be one of {', '.join(REVERSE_FRAMES)} "
                f"(got {self.reverse_frame!r})"
            )
        if self.uncertainty_tracks not in UNCERTAIN_TRACKS:
            raise ValueError(
                f"uncertainty_tracks: must be one of {', '.join(UNCERTAIN_TRACKS)} "
                f"(got {self.uncertainty_tracks!r})"
            )
        if self.track_error_tracks not in ERROR_TRACKS:
            raise ValueError(
                f"track_error_tracks: must be one of {', '.join(ERROR_TRACKS)} "
                f"(got {self.track_error_tracks!r})"
            )
        if self.stall_sides not in STALL_SIDES:
            raise ValueError(
                f"stall_sides: must be one of {', '.join(STALL_SIDES)} (got {self.stall_sides!r})"
            )
        if not isinstance(self.give_way_min_readings, int):
            raise ValueError(
                f"give_way_min_readings: must be an integer (got {self.give_way_min_readings!r})"
            )
        if not isinstance(self.sectors, int):
            raise ValueError(f"sectors: must be an integer (got {self.sectors!r})")
        check_bounds(self)
