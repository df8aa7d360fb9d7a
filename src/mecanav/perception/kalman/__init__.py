"""Constant-velocity Kalman tracker over sonar detections ("kalman", the default method).

Each track carries a state (x, y, vx, vy) in the world frame and its covariance. Between
updates the state follows a constant-velocity model with white-acceleration process noise of
spectral density q: per axis F = [[1, dt], [0, 1]], Q = q [[dt³/3, dt²/2], [dt²/2, dt]].
Prediction is lazy: an update without readings only advances the time, and the next readings
(or :func:`state_tracks`) predict over the whole interval, exactly as tick by tick would.

The echoes of one update, of all sensors and worlds, are processed together in rounds (see
:mod:`mecanav.perception.kalman.tracker`): each goes to the nearest track of its world within the gate
``gate_chi2``; a track chosen by several sensors' echoes takes them one after another, lowest
sensor first, so overlapping cones that see one obstacle in the same cycle refine the same
track in turn and beams at different angles pin it down in both directions.

Two measurement models (``measurement_model``):

- ``"centre"``: the track is corrected with the detection centre (on the axis at range + R_ob)
  and its cone covariance (σ_b = (fov/2)/√3), and associated by the Mahalanobis distance to
  that centre. A perpendicular crossing then looks almost static: every detection lies on the
  axis whatever the obstacle's true bearing.
- ``"cone"`` (default): the cone model of the sonar itself. A range r says the disc's centre
  lies on a locus (:func:`mecanav.perception.geometry.range_locus`): the arc of radius
  r + R_ob about the apex between the cone's edges, where the range is d - R_ob, continued
  beyond each edge by an arc of radius R_ob about the point at r on the edge ray, where the
  edge ray is the first to hit the disc and the range grows steeply as the centre moves
  outward (so the lateral position is observed there).

  * Association: the distance of the track from that locus over its standard deviation
    across it; where that fails, the prior's Mahalanobis distance to the locus.
  * Update, far from the sensor (``locus_range_m``) or with a prior tight compared with the
    disc: the echo's cone constraint (the disc meets the cone) and an extended Kalman step
    with the range (iterated when ``range_iterations`` > 1).
  * Update near the sensor, where a disc covers the whole cone and may echo with its centre
    up to fov/2 + asin(R_ob/d) off the axis: the posterior is integrated along the locus (the
    prior restricted to it, the range noise across it) and moment-matched; the velocity
    follows by Gaussian conditioning on the position. A linearization at the prior mean
    there can land on the wrong arc and make the track confidently wrong, its velocity
    taking up the position's jumps. The silences of the other sensors fired in the same
    update enter that integration as likelihoods, which often singles out one end of an edge
    arc ("seen by this one, not by that one").
  * Births: the locus' own moments (in closed form far out, by the same integration with
    the silences near the sensor), not a point on the axis.
  * Silence (negative information): a fired sensor without an echo, or with an echo farther
    than a track's predicted range by more than max(5 σ_r, R_ob), says the other tracks'
    discs are outside its cone, unless it missed them (probability ``miss_prob``) or the
    disc is nearer than ``range_min_m``, where the sonar reports nothing. It is imposed by
    truncating the Gaussian along the edge normal (moment matching), the edge softened by
    ``cone_edge_std_m``. With the two forward sensors a few centimetres apart, "seen by one,
    not the other" confines a crossing obstacle to a narrow band at a cone edge, which fixes
    its side and, over time, its speed. This relies on the cone edges being where the sensor
    model puts them; a beam with a soft edge calls for a wider ``cone_edge_std_m``.

An unassociated detection starts a track (velocity 0 with standard deviation
``init_velocity_std_m_s`` across the path and ``init_velocity_along_std_m_s`` along it) unless
a track lies within ``birth_radius_m`` of it. If that track was seen within
``crowd_stale_s`` the detection is dropped, which keeps one just outside the gate from
spawning duplicates; if it has been coasting longer (through the blind sectors between the
cones) it may have drifted off its obstacle, and the detection re-acquires it: its position
covariance widens by a newborn's spread and the detection updates it, so that it keeps its
identity and its velocity. Of two tracks closer than ``merge_radius_m`` whose velocities agree
within ``merge_velocity_chi2`` the one seen less recently, then the one with fewer readings, is
dropped (a disc coasting behind a nearer one keeps its track). A track is deleted when not
seen for ``track_timeout_s`` or when its position standard deviation exceeds
``max_position_std_m``. A track reports a crossing
direction only when its cross-path velocity exceeds ``min_speed_m_s`` and ``direction_sigma``
of its standard deviation.

The state keeps empty slots as NaN, so that :func:`state_tracks` hands out read-only views of
its arrays (or, between readings, the predicted positions and the valid tracks' predicted
covariances) without copies.

The modules, one concept each:

- :mod:`~mecanav.perception.kalman.options`: :class:`KalmanOptions`, the settings;
- :mod:`~mecanav.perception.kalman.state`: the frozen state, its compact form, the work copy;
- :mod:`~mecanav.perception.kalman.readings`: the echoes of one update as reading rows;
- :mod:`~mecanav.perception.kalman.prediction`: the constant-velocity prediction;
- :mod:`~mecanav.perception.kalman.association`: gate distances and nearest-track choice;
- :mod:`~mecanav.perception.kalman.correction`: the Kalman corrections and truncations;
- :mod:`~mecanav.perception.kalman.update`: what an echo does to its track, per model;
- :mod:`~mecanav.perception.kalman.locus`: the integration along the cone locus;
- :mod:`~mecanav.perception.kalman.silence`: negative information from silent sensors;
- :mod:`~mecanav.perception.kalman.lifecycle`: birth, re-acquisition, merging, expiry;
- :mod:`~mecanav.perception.kalman.frames`: sensor-frame transforms, 2 x 2 algebra;
- :mod:`~mecanav.perception.kalman.tracker`: one update, the track table, the tracker.

Code that works in place (``out=`` arguments, ``+=`` on temporaries, flat views written
through) does so to spare allocations on the hot path and says so where it happens.
"""

from mecanav.perception.kalman.options import MEASUREMENT_MODELS, KalmanOptions
from mecanav.perception.kalman.prediction import predict, transition
from mecanav.perception.kalman.state import KalmanState, init_state
from mecanav.perception.kalman.tracker import KalmanTracker, state_tracks, update_state

__all__ = [
    "MEASUREMENT_MODELS",
    "KalmanOptions",
    "KalmanState",
    "KalmanTracker",
    "init_state",
    "predict",
    "state_tracks",
    "transition",
    "update_state",
]
