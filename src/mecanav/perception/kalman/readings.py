"""The echoes of one update as reading rows: sensor pose, axis, range and its noise per echo.

All fired sensors of all worlds are transformed to the world once per update (sensor-major,
column-major rows); the association, the updates and the silences then gather the rows of
the echoes or of the (sensor, world) pairs they need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.perception.geometry import beam_covariance, cone_bearing_std, sensor_frame_components
from mecanav.perception.kalman.frames import nonzero2
from mecanav.perception.kalman.options import KalmanOptions
from mecanav.perception.tracks import world_time
from mecanav.sensing.layout import SonarLayout

_COLUMNS = ("x", "y", "heading", "ux", "uy", "range", "range_std", "clear_limit", "var_across")
"""Columns of the per-sensor reading rows (see :class:`ReadingRows`)."""


@dataclass(frozen=True)
class ReadingRows:
    """The readings of one update, per fired sensor and as a list of echoes.

    A reading row (see :data:`_COLUMNS`) holds [x, y, heading, ux, uy, range, σ_r,
    clear_limit, var_across]: the sensor pose and unit axis, the range (0 without an echo),
    the assumed range standard deviation, the range within which a silent sensor or a farther
    echo clears a disc (max(5 σ_r, R_ob) short of the echo, else ``range_max_m``), and for
    the "centre" model the across-beam variance of the detection centre.
    """

    cols: np.ndarray
    """(9, S_f, N) reading rows of the S_f sensors fired in some world, column-major: row
    (s, n) is ``cols[:, s, n]``, and each column is contiguous."""
    fired: np.ndarray
    """(S_f, N) bool, True where the sensor fired."""
    t_s: float | np.ndarray
    """Time of the readings [s], or (N,) each world's own."""
    sensor: np.ndarray
    """(E,) fired-sensor index (into ``cols``) of each echo; echoes are ordered by sensor, then
    world."""
    world: np.ndarray
    """(E,) world of each echo."""
    g: np.ndarray
    """(E, 9) reading rows of the echoes."""
    radius_m: float
    """Obstacle radius R_ob [m]."""

    def time_of(self, worlds: np.ndarray) -> float | np.ndarray:
        """Time of the readings of ``worlds`` [s]: the one time, or each world's own."""
        return world_time(self.t_s, worlds)

    @property
    def n_fired(self) -> int:
        """S_f, the number of sensors fired in some world."""
        return self.cols.shape[1]

    def column(self, c: int, sensors: np.ndarray | slice, worlds: np.ndarray) -> np.ndarray:
        """Column c of the rows (sensors, worlds): (k,) for index arrays (k,) each, or
        (S_f, k) for ``sensors`` a slice (all fired sensors) and worlds (k,)."""
        if isinstance(sensors, slice):
            return np.take(self.cols[c, sensors], worlds, axis=1)
        return np.take(self.cols[c].reshape(-1), sensors * self.cols.shape[2] + worlds)

    def rows(self, sensors: np.ndarray, worlds: np.ndarray) -> np.ndarray:
        """(k, 9) C-contiguous reading rows of (sensors, worlds) (k,) each."""
        return _column_rows(self.cols, sensors * self.cols.shape[2] + worlds)

    def centre(self, g: np.ndarray) -> np.ndarray:
        """(k, 2) obstacle centres on the sensor axes at range + R_ob of reading rows g."""
        return g[:, 0:2] + (g[:, 5:6] + self.radius_m) * g[:, 3:5]

    def cov(self, g: np.ndarray) -> np.ndarray:
        """(k, 2, 2) cone covariances of those centres: σ_r along the beam, column 8 across."""
        return beam_covariance(None, g[:, 6] ** 2, g[:, 8], g[:, 3:5])


def reading_rows(
    r: np.ndarray,
    fired: np.ndarray,
    pose: np.ndarray,
    t_s: float | np.ndarray,
    cfg: KalmanOptions,
    layout: SonarLayout,
) -> ReadingRows:
    """Reading rows of the sensors fired in some world, from ranges r (N, S) and fired (N, S).

    One sensor-frame transform in sensor-major order for all sensors. Where there is no echo
    the range is taken as 0; those entries are never read as ranges.
    """
    # The columns are filled in place (np.take with out=) into one (9, S_f, N) array.
    radius = cfg.obstacle_radius_m
    fired_sn = fired.T
    used = np.flatnonzero(np.any(fired_sn, axis=1))
    r_sn = r.T[used]
    has = np.isfinite(r_sn)
    r0 = np.where(has, r_sn, 0.0)
    cols = np.empty((len(_COLUMNS), *r0.shape))
    for c, a in zip((0, 1, 3, 4), sensor_frame_components(layout, pose), strict=True):
        np.take(a, used, axis=0, out=cols[c])
    cols[5] = r0
    pointing = np.asarray(layout.pointing_angle_rad)[used]
    cols[2] = pose[:, 2] + pointing[:, None]
    std = cfg.range_std(r0)
    cols[6] = std
    # A farther echo clears a track only beyond a margin that range noise does not bridge.
    margin = np.maximum(5.0 * std, radius)
    cols[7] = np.where(has, r0 - margin, cfg.range_max_m)
    centre_model = cfg.measurement_model == "centre"
    cols[8] = ((r0 + radius) * cone_bearing_std(cfg.fov_rad)) ** 2 if centre_model else 0.0
    sensor, world = nonzero2(has)
    return ReadingRows(
        cols=cols,
        fired=fired_sn[used],
        t_s=t_s,
        sensor=sensor,
        world=world,
        g=_column_rows(cols, sensor * r0.shape[1] + world),
        radius_m=radius,
    )


def _column_rows(cols: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """(k, C) C-contiguous rows at flat indices ``flat`` of column-major arrays cols (C, ...)."""
    return np.ascontiguousarray(np.take(cols.reshape(cols.shape[0], -1), flat, axis=1).T)
