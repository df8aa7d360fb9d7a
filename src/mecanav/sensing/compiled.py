"""numba-compiled sonar: sensor poses, cone geometry and the noisy sensor model in one kernel.

:meth:`mecanav.sensing.sonar.SonarArray.ranges` with the numpy functions of
:mod:`mecanav.sensing.sonar` and :mod:`mecanav.sensing.noise` is the reference. The kernel
repeats their arithmetic operation for operation, one world after another (world i's readings
never depend on N), and leaves out only the work whose result is thrown away: the discs of
inactive slots. Sines and cosines agree with numpy's bit for bit; the logarithm of the
Box-Muller transform may differ from numpy's by one unit in the last place, which the range
quantization absorbs (the ranges then agree bit for bit unless a noisy range falls within
1e-16 m of a rounding boundary).

Every kernel takes one array type per argument (C-contiguous, writable; :func:`kernel_array`),
so that it compiles once. The loop over worlds and the row functions are compiled without
numba's reference counting (``_nrt=False``: they allocate nothing), so a world's row views
and calls count no array up and down. The kernels are compiled on first call and cached on disk
(``cache=True``); :func:`warm` compiles or loads them ahead of time. :func:`sonar_rows_threads`
spreads the worlds over numba's threads in contiguous spans (:mod:`mecanav.threads`), with
the serial loop's ranges bit for bit.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from mecanav.threads import MIN_WORLDS, SHORT_MIN_WORLDS, spans

# Layout of the constants vector the kernel reads (see sonar_constants()).
MOUNT_R, CH, SH, RANGE_MIN, RANGE_MAX, NOISE_STD, NOISE_FRAC, QUANT, DROPOUT = range(9)
N_CONSTANTS = 9

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MUL1 = np.uint64(0xBF58476D1CE4E5B9)
_MUL2 = np.uint64(0x94D049BB133111EB)
_SALT_COUNTER = np.uint64(0xD1B54A32D192ED03)
_SALT_STREAM = np.uint64(0x8CB92BA72F3D8DD7)
_DOMAIN_NORMAL = np.uint64(0x5851F42D4C957F2D)
_S11, _S27, _S30, _S31 = np.uint64(11), np.uint64(27), np.uint64(30), np.uint64(31)
_TWO_POW_M53 = 2.0**-53
_TWO_PI = 2.0 * np.pi


def kernel_array(x: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """``x`` as a writable C-contiguous array of ``dtype``, copied only when it is not one.

    The kernels are compiled for exactly this array type, so that no other input layout
    (strided, read-only, broadcast) triggers a second compilation.
    """
    if type(x) is not np.ndarray:
        x = np.asarray(x)
    d = x.dtype  # (`is` first: built-in dtypes are singletons, numba's arrays carry their own)
    if d is _DTYPES.get(dtype) or d == dtype:
        flags = x.flags
        if flags.c_contiguous and flags.writeable:
            return x
    return np.array(x, dtype=dtype, order="C")


_DTYPES = {t: np.dtype(t) for t in (np.float64, np.bool_, np.uint64, np.int64)}
"""The dtype objects of the kernels' array types."""


def sonar_constants(config: object) -> np.ndarray:
    """The numbers the kernel reads from a :class:`mecanav.sensing.sonar.SonarConfig`, (9,)."""
    half = 0.5 * config.fov_rad
    k = np.zeros(N_CONSTANTS)
    k[MOUNT_R] = config.layout.mount_radius_m
    k[CH], k[SH] = math.cos(half), math.sin(half)
    k[RANGE_MIN], k[RANGE_MAX] = config.range_min_m, config.range_max_m
    k[NOISE_STD], k[NOISE_FRAC] = config.noise_std_m, config.noise_range_frac
    k[QUANT], k[DROPOUT] = config.quantization_m, config.dropout_prob
    return k


@numba.njit(cache=True, _nrt=False)
def _mix64(z: np.uint64) -> np.uint64:
    """SplitMix64 finalizer of :func:`mecanav.sensing.noise.mix64`, for one value."""
    z = (z ^ (z >> _S30)) * _MUL1
    z = (z ^ (z >> _S27)) * _MUL2
    return z ^ (z >> _S31)


@numba.njit(cache=True, _nrt=False)
def _draw_key(seed: np.uint64, counter: np.uint64, stream: np.uint64) -> np.uint64:
    """:func:`mecanav.sensing.noise.draw_keys` of one world."""
    key = _mix64(seed + _GAMMA)
    key = _mix64(key ^ (counter * _SALT_COUNTER + _GAMMA))
    return _mix64(key ^ (stream * _SALT_STREAM + _GAMMA))


@numba.njit(cache=True, _nrt=False)
def _unit(key: np.uint64, j: int) -> float:
    """Uniform in [0, 1) of output j (0-based) of the SplitMix64 generator started at ``key``."""
    bits = _mix64(key + np.uint64(j + 1) * _GAMMA)
    return float(bits >> _S11) * _TWO_POW_M53


@numba.njit(cache=True, _nrt=False)
def _nearest_hit(
    sx: float, sy: float, ux: float, uy: float, cx: float, cy: float, radius: float, k: np.ndarray
) -> float:
    """:func:`mecanav.sensing.sonar._nearest_in_cone` of one disc and one cone (inf if none)."""
    rel_x, rel_y = cx - sx, cy - sy
    along = rel_x * ux + rel_y * uy
    across = abs(rel_y * ux - rel_x * uy)
    ch, sh = k[CH], k[SH]
    d = along * along + across * across
    c = d - radius * radius
    if c <= 0.0:
        return 0.0
    if across * ch <= along * sh:
        return math.sqrt(d) - radius
    b = along * ch + across * sh
    t = b * b - c
    if t < 0.0 or b <= 0.0:
        return np.inf
    return c / (math.sqrt(t) + b)


@numba.njit(cache=True, _nrt=False)
def _exact_row(
    pose: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    fired: np.ndarray,
    mount: np.ndarray,
    point: np.ndarray,
    k: np.ndarray,
    out: np.ndarray,
) -> None:
    """Exact ranges of one world's fired sensors into ``out`` (S,), NaN elsewhere."""
    theta = pose[2]
    for s in range(fired.shape[0]):
        out[s] = np.nan
        if not fired[s]:
            continue
        m = theta + mount[s]
        sx = pose[0] + k[MOUNT_R] * np.cos(m)
        sy = pose[1] + k[MOUNT_R] * np.sin(m)
        heading = np.pi - np.mod(np.pi - (theta + point[s]), 2 * np.pi)
        ux, uy = np.cos(heading), np.sin(heading)
        nearest = np.inf
        for j in range(active.shape[0]):
            if active[j]:
                hit = _nearest_hit(sx, sy, ux, uy, centres[j, 0], centres[j, 1], radii[j], k)
                nearest = min(nearest, hit)
        if k[RANGE_MIN] <= nearest <= k[RANGE_MAX]:
            out[s] = nearest


@numba.njit(cache=True, _nrt=False)
def _measure_row(out: np.ndarray, seed: np.uint64, counter: np.uint64, k: np.ndarray) -> None:
    """:func:`mecanav.sensing.sonar.measure` of one world's exact ranges ``out`` (S,), in place."""
    n = out.shape[0]
    if k[NOISE_STD] > 0.0 or k[NOISE_FRAC] > 0.0:
        key = _draw_key(seed, counter, np.uint64(0)) ^ _DOMAIN_NORMAL
        for s in range(n):
            u1, u2 = _unit(key, 2 * s), _unit(key, 2 * s + 1)
            z = math.sqrt(-2.0 * math.log1p(-u1)) * math.cos(_TWO_PI * u2)
            out[s] = out[s] + (k[NOISE_STD] + k[NOISE_FRAC] * out[s]) * z
    q = k[QUANT]
    for s in range(n):
        v = out[s]
        if math.isnan(v):
            continue
        if q > 0.0:
            v = np.rint(v / q) * q
        out[s] = min(max(v, k[RANGE_MIN]), k[RANGE_MAX])
    if k[DROPOUT] > 0.0:
        key = _draw_key(seed, counter, np.uint64(1))
        for s in range(n):
            if _unit(key, s) < k[DROPOUT]:
                out[s] = np.nan


@numba.njit(cache=True)
def sonar_rows(
    pose: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    seeds: np.ndarray,
    counter: np.uint64,
    fired: np.ndarray,
    mount: np.ndarray,
    point: np.ndarray,
    k: np.ndarray,
    out: np.ndarray,
) -> None:
    """Noisy ranges (N, S) [m] of the fired sensors of N worlds, NaN elsewhere, written into
    ``out`` (nothing is returned: a returned array is boxed for Python, about a microsecond).

    Args:
        pose: (N, 3) robot poses.
        centres: (N, K, 2) obstacle centres.
        radii: (N, K) obstacle radii.
        active: (N, K) bool, the slots that hold an obstacle.
        seeds: (N,) uint64 noise seeds.
        counter: Noise counter of this reading.
        fired: (S,) bool, the sensors due.
        mount: (S,) body-frame mount bearings [rad].
        point: (S,) body-frame pointing angles [rad].
        k: Constants of :func:`sonar_constants`.
        out: (N, S) the ranges' array (every entry written).
    """
    n = pose.shape[0]
    _sonar_span(0, n, pose, centres, radii, active, seeds, counter, fired, mount, point, k, out)


@numba.njit(cache=True, parallel=True)
def sonar_rows_threads(
    pose: np.ndarray, centres: np.ndarray, radii: np.ndarray, active: np.ndarray,
    seeds: np.ndarray, counter: np.uint64, fired: np.ndarray, mount: np.ndarray,
    point: np.ndarray, k: np.ndarray, out: np.ndarray, n_spans: int,
) -> None:  # fmt: skip
    """:func:`sonar_rows` with the worlds cut into ``n_spans`` contiguous spans run on numba's
    threads: each world runs the same code on the same inputs as in the serial loop and writes
    only its own row, so the ranges are the serial ones bit for bit, whatever the spans."""
    n = pose.shape[0]
    for b in numba.prange(n_spans):
        _sonar_span(
            b * n // n_spans, (b + 1) * n // n_spans, pose, centres, radii, active, seeds,
            counter, fired, mount, point, k, out,
        )  # fmt: skip


@numba.njit(cache=True, _nrt=False)
def _sonar_span(lo, hi, pose, centres, radii, active, seeds, counter, fired, mount, point, k,
                out):  # fmt: skip
    """Worlds lo..hi-1 of :func:`sonar_rows` (then its arguments), compiled without reference
    counting (it allocates nothing): each world's row views and calls then count no array up
    and down."""
    for i in range(lo, hi):
        _exact_row(pose[i], centres[i], radii[i], active[i], fired, mount, point, k, out[i])
        _measure_row(out[i], seeds[i], counter, k)


def layout_angles(config: object) -> tuple[np.ndarray, np.ndarray]:
    """(mount bearings (S,), pointing angles (S,)) [rad] of the layout, as the kernel reads them."""
    layout = config.layout
    return (
        np.array(layout.mount_angle_rad, dtype=float),
        np.array(layout.pointing_angle_rad, dtype=float),
    )


def obstacle_arrays(radii: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(radii (N, K) [m], mask (N, K)) as :func:`sonar_rows` takes them (writable copies)."""
    if radii.shape != active.shape:
        radii = np.broadcast_to(radii, active.shape)
    return kernel_array(radii), kernel_array(active, np.bool_)


def sonar_ranges(
    constants: np.ndarray,
    angles: tuple[np.ndarray, np.ndarray],
    robot_pose: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    active: np.ndarray,
    seeds: np.ndarray,
    counter: int,
    fired: np.ndarray,
    ready: bool = False,
) -> np.ndarray:
    """:func:`sonar_rows` from the arrays :meth:`SonarArray.ranges` receives (any layout).

    ``constants`` and ``angles`` come from :func:`sonar_constants` and :func:`layout_angles`;
    ``ready``: ``radii`` and ``active`` are :func:`obstacle_arrays`'s already.
    """
    n = robot_pose.shape[0]
    if not ready:
        radii, active = obstacle_arrays(radii, active)
    if seeds.shape != (n,):
        seeds = np.broadcast_to(seeds, (n,))
    out = np.empty((n, fired.shape[0]))
    args = (
        kernel_array(robot_pose), kernel_array(centres), radii, active,
        kernel_array(seeds, np.uint64), np.uint64(counter), kernel_array(fired, np.bool_),
        angles[0], angles[1], constants, out,
    )  # fmt: skip
    n_spans = spans(n, SHORT_MIN_WORLDS)  # (over threads: the serial loop's bits)
    if n_spans == 1:
        sonar_rows(*args)
    else:
        sonar_rows_threads(*args, n_spans)
    return out


def warm() -> float:
    """Compile (or load from the disk cache) the sonar kernel; returns the seconds it took."""
    from mecanav.sensing.sonar import SonarConfig

    t0 = time.perf_counter()
    cfg = SonarConfig(dropout_prob=0.5)
    sonar_ranges(
        sonar_constants(cfg),
        layout_angles(cfg),
        np.zeros((1, 3)),
        np.ones((1, 1, 2)),
        np.full((1, 1), 0.15),
        np.ones((1, 1), dtype=bool),
        np.zeros(1, dtype=np.uint64),
        0,
        np.ones(cfg.layout.n_sensors, dtype=bool),
    )
    if spans(MIN_WORLDS) > 1:  # the threaded kernel too, when large batches will use it
        n, s = MIN_WORLDS, cfg.layout.n_sensors
        sonar_rows_threads(
            np.zeros((n, 3)), np.ones((n, 1, 2)), np.full((n, 1), 0.15), np.ones((n, 1), bool),
            np.zeros(n, np.uint64), np.uint64(0), np.ones(s, bool), *layout_angles(cfg),
            sonar_constants(cfg), np.empty((n, s)), 2,
        )  # fmt: skip
    return time.perf_counter() - t0
