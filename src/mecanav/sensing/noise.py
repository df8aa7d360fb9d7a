"""Counter-based random numbers, vectorized over a batch of worlds.

Every draw is a pure function of ``(seed, counter, stream, element index)``: world ``i`` keeps
its own ``seed`` and the simulator passes a tick counter, so the numbers world ``i`` sees never
depend on how many other worlds share the batch, on their order, or on how often other code drew
numbers before. There is no hidden generator state, hence no loop over worlds.

The bits come from the SplitMix64 output function (Steele, Lea and Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014): the key of a draw is the seed hashed together with
the counter and the stream, and element ``j`` of the draw is ``mix64(key + (j + 1) * GAMMA)``,
exactly the ``j``-th output of a SplitMix64 generator started at ``key``. Normal deviates are made
from pairs of uniforms with the Box-Muller transform.

Use a different ``stream`` for each purpose (e.g. range noise and dropout) at the same counter so
that the two draws are independent.
"""

from __future__ import annotations

import math

import numpy as np

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MUL1 = np.uint64(0xBF58476D1CE4E5B9)
_MUL2 = np.uint64(0x94D049BB133111EB)
_SALT_COUNTER = np.uint64(0xD1B54A32D192ED03)
_SALT_STREAM = np.uint64(0x8CB92BA72F3D8DD7)
_DOMAIN_NORMAL = np.uint64(0x5851F42D4C957F2D)
_TWO_POW_M53 = 2.0**-53
_U64_MAX = 2**64 - 1
_U64 = np.dtype(np.uint64)


def mix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64 finalizer: a bijective avalanche hash of uint64 values, same shape."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * _MUL1
        z = (z ^ (z >> np.uint64(27))) * _MUL2
    return z ^ (z >> np.uint64(31))


def _as_seeds(seeds: np.ndarray | list[int]) -> np.ndarray:
    """Seeds as a 1-D uint64 array (N,); ValueError for other shapes or negative values."""
    if type(seeds) is np.ndarray and seeds.dtype is _U64 and seeds.ndim == 1:
        return seeds  # (the common case, as the simulator hands them over)
    arr = np.asarray(seeds)
    if arr.ndim != 1:
        raise ValueError(f"seeds: must be a 1-D array of N seeds (got shape {arr.shape})")
    if arr.dtype != np.uint64:
        if arr.size and (not np.issubdtype(arr.dtype, np.integer) or arr.min() < 0):
            raise ValueError(f"seeds: must be non-negative integers (got dtype {arr.dtype})")
        arr = arr.astype(np.uint64)
    return arr


def _check_word(name: str, value: int) -> np.uint64:
    """A Python int in [0, 2**64) as np.uint64; ValueError otherwise."""
    if type(value) is int and 0 <= value <= _U64_MAX:  # (the common case, without conversions)
        return np.uint64(value)
    if not isinstance(value, int | np.integer) or not 0 <= int(value) <= _U64_MAX:
        raise ValueError(f"{name}: must be an integer in [0, 2**64) (got {value!r})")
    return np.uint64(int(value))


def check_draw(
    seeds: np.ndarray, counter: int, stream: int = 0
) -> tuple[np.ndarray, np.uint64, np.uint64]:
    """The arguments of a draw as (seeds (N,) uint64, counter, stream); ValueError if invalid.

    What :func:`draw_keys` accepts, for a caller that may skip a draw whose values it would not
    use and still wants the same errors.
    """
    return _as_seeds(seeds), _check_word("counter", counter), _check_word("stream", stream)


def checked_seeds(seeds: np.ndarray, counter: int) -> np.ndarray:
    """``check_draw(seeds, counter)[0]``: the seeds of a draw of stream 0 (ValueError as
    :func:`check_draw` raises it), the counter's check answered without numpy when it is a
    Python int in range (a reading's every tick)."""
    if type(counter) is int and 0 <= counter <= _U64_MAX:
        if type(seeds) is np.ndarray and seeds.dtype is _U64 and seeds.ndim == 1:
            return seeds  # (_as_seeds' common case, without its call)
        return _as_seeds(seeds)
    return check_draw(seeds, counter)[0]


def draw_keys(seeds: np.ndarray, counter: int, stream: int = 0) -> np.ndarray:
    """Per-world keys (N,) uint64 of one draw: a hash of (seed, counter, stream).

    Args:
        seeds: One non-negative integer seed per world, shape (N,).
        counter: Draw counter, e.g. the control tick, in [0, 2**64).
        stream: Purpose of the draw, in [0, 2**64); distinct streams are independent.

    Returns:
        The SplitMix64 starting states of the draw, shape (N,).
    """
    s, c, k = check_draw(seeds, counter, stream)
    with np.errstate(over="ignore"):
        key = mix64(s + _GAMMA)
        key = mix64(key ^ (c * _SALT_COUNTER + _GAMMA))
        key = mix64(key ^ (k * _SALT_STREAM + _GAMMA))
    return key


def _unshift(z: np.ndarray, shift: int) -> np.ndarray:
    """The inverse of ``z ^ (z >> shift)`` on uint64 values."""
    x = z.copy()
    for _ in range(64 // shift):
        x = z ^ (x >> np.uint64(shift))
    return x


_INV1 = np.uint64(pow(int(_MUL1), -1, 2**64))
_INV2 = np.uint64(pow(int(_MUL2), -1, 2**64))


def unmix64(z: np.ndarray) -> np.ndarray:
    """The inverse of :func:`mix64`: ``unmix64(mix64(z)) == z`` for every uint64 z."""
    with np.errstate(over="ignore"):
        z = _unshift(np.asarray(z, dtype=np.uint64), 31) * _INV2
        z = _unshift(z, 27) * _INV1
    return _unshift(z, 30)


def counter_seeds(seeds: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """Seeds (N,) whose draws at counter 0 are those of ``seeds`` at per-world ``counters``.

    ``draw_keys(counter_seeds(s, c), 0, stream)[i] == draw_keys(s[i:i+1], c[i], stream)[0]``
    for every stream, so a batch whose worlds are at different ticks draws each world's
    numbers in one call with counter 0.

    Args:
        seeds: (N,) non-negative integer seeds.
        counters: (N,) non-negative integer counters, below 2**64.
    """
    s = _as_seeds(seeds)
    c = np.broadcast_to(np.asarray(counters), s.shape)
    if c.size and (not np.issubdtype(c.dtype, np.integer) or c.min() < 0):
        raise ValueError(f"counters: must be non-negative integers (got {c.dtype})")
    c = c.astype(np.uint64)
    with np.errstate(over="ignore"):
        key = mix64(s + _GAMMA) ^ (c * _SALT_COUNTER + _GAMMA) ^ _GAMMA
        return unmix64(key) - _GAMMA


def _mix64_inplace(z: np.ndarray) -> np.ndarray:
    """:func:`mix64` of a uint64 array, computed in place (z is overwritten and returned)."""
    t = np.right_shift(z, np.uint64(30))
    z ^= t
    z *= _MUL1
    z ^= np.right_shift(z, np.uint64(27), out=t)
    z *= _MUL2
    z ^= np.right_shift(z, np.uint64(31), out=t)
    return z


def _bits(keys: np.ndarray, count: int) -> np.ndarray:
    """The first ``count`` SplitMix64 outputs from each key, shape (N, count) uint64."""
    j = np.arange(1, count + 1, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return _mix64_inplace(keys[:, None] + j[None, :] * _GAMMA)


def _unit(bits: np.ndarray) -> np.ndarray:
    """Uniform floats in [0, 1) from the top 53 bits of uint64 values."""
    return (bits >> np.uint64(11)).astype(np.float64) * _TWO_POW_M53


def uniform(
    seeds: np.ndarray, counter: int, shape_tail: tuple[int, ...] = (), stream: int = 0
) -> np.ndarray:
    """Uniform deviates in [0, 1), shape (N, *shape_tail), world i a function of seeds[i] only.

    Args:
        seeds: One non-negative integer seed per world, shape (N,).
        counter: Draw counter, e.g. the control tick, in [0, 2**64).
        shape_tail: Shape of the draw of one world, e.g. (S,) for one value per sensor.
        stream: Purpose of the draw; use distinct streams for independent quantities.

    Returns:
        Float64 array (N, *shape_tail) with values in [0, 1) on a 2**-53 grid.
    """
    keys = draw_keys(seeds, counter, stream)
    count = math.prod(shape_tail)
    return _unit(_bits(keys, count)).reshape(keys.shape[0], *shape_tail)


def normal(
    seeds: np.ndarray, counter: int, shape_tail: tuple[int, ...] = (), stream: int = 0
) -> np.ndarray:
    """Standard normal deviates, shape (N, *shape_tail), world i a function of seeds[i] only.

    Box-Muller on two uniforms per value: z = sqrt(-2 ln(1 - u1)) cos(2 pi u2). The keys differ
    from those of :func:`uniform` with the same arguments, so the two never share bits.

    Args:
        seeds: One non-negative integer seed per world, shape (N,).
        counter: Draw counter, e.g. the control tick, in [0, 2**64).
        shape_tail: Shape of the draw of one world, e.g. (S,) for one value per sensor.
        stream: Purpose of the draw; use distinct streams for independent quantities.

    Returns:
        Float64 array (N, *shape_tail), finite (|z| < 8.6).
    """
    keys = draw_keys(seeds, counter, stream) ^ _DOMAIN_NORMAL
    count = math.prod(shape_tail)
    u = _unit(_bits(keys, 2 * count))
    radius = np.sqrt(-2.0 * np.log1p(-u[:, 0::2]))
    z = radius * np.cos((2.0 * np.pi) * u[:, 1::2])
    return z.reshape(keys.shape[0], *shape_tail)
