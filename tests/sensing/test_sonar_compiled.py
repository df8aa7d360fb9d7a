"""The compiled sonar kernel against the numpy reference: same readings, same errors."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.sensing.sonar import SonarArray, SonarConfig, due_sensors

CONFIGS = {
    "default": SonarConfig(),
    "dropout": SonarConfig(dropout_prob=0.2),
    "exact": SonarConfig(noise_std_m=0.0, noise_range_frac=0.0, quantization_m=0.0),
    "groups": SonarConfig(firing="groups", noise_range_frac=0.05, quantization_m=0.0),
}


def _scene(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Random poses, eight slots of discs (some inactive, NaN there) within range, seeds."""
    pose = np.column_stack([rng.uniform(-1, 1, (n, 2)), rng.uniform(-7, 7, n)])
    centres = rng.uniform(-3, 3, (n, 8, 2))
    active = rng.random((n, 8)) < 0.7
    centres[~active] = np.nan
    radii = np.where(active, rng.uniform(0.05, 0.4, (n, 8)), 0.0)
    seeds = rng.integers(0, 2**63, n, dtype=np.uint64)
    return pose, centres, radii, active, seeds


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("n", [1, 5, 700])
def test_compiled_readings_equal_numpy(name: str, n: int) -> None:
    cfg = CONFIGS[name]
    compiled, reference = SonarArray(cfg), SonarArray(cfg, compiled=False)
    rng = np.random.default_rng(n)
    echoes = 0
    for k in range(6):
        pose, centres, radii, active, seeds = _scene(n, rng)
        t = 0.02 * k
        a, fa = compiled.ranges(pose, centres, radii, active, seeds, k, t - 0.02, t)
        b, fb = reference.ranges(pose, centres, radii, active, seeds, k, t - 0.02, t)
        assert np.array_equal(fa, fb)
        assert np.array_equal(np.isnan(a), np.isnan(b))
        if np.isfinite(b).any():
            assert np.nanmax(np.abs(a - b)) <= 1e-12
        echoes += int(np.isfinite(b).sum())
    assert echoes > 0


def test_compiled_world_alone_equals_world_in_batch() -> None:
    sonar = SonarArray(SonarConfig(dropout_prob=0.1))
    pose, centres, radii, active, seeds = _scene(40, np.random.default_rng(3))
    batch, _ = sonar.ranges(pose, centres, radii, active, seeds, 7, -1.0, 0.0)
    for i in (0, 17, 39):
        s = slice(i, i + 1)
        alone, _ = sonar.ranges(pose[s], centres[s], radii[s], active[s], seeds[s], 7, -1.0, 0.0)
        assert np.array_equal(alone, batch[s], equal_nan=True)


def test_compiled_takes_any_input_layout() -> None:
    """Strided, read-only and broadcast inputs give the readings of their contiguous copies."""
    sonar = SonarArray(SonarConfig())
    pose, centres, radii, active, seeds = _scene(6, np.random.default_rng(4))
    want, _ = sonar.ranges(pose, centres, radii, active, seeds, 3, -1.0, 0.0)
    state = np.concatenate([pose, np.zeros((6, 3))], axis=1)
    centres_ro = centres.copy()
    centres_ro.flags.writeable = False
    got, _ = sonar.ranges(state[:, :3], centres_ro, radii, active, list(seeds), 3, -1.0, 0.0)
    assert np.array_equal(got, want, equal_nan=True)


@pytest.mark.parametrize("compiled", [True, False])
def test_bad_seeds_raise_on_both_paths(compiled: bool) -> None:
    sonar = SonarArray(SonarConfig(), compiled=compiled)
    pose, centres, radii, active, _ = _scene(2, np.random.default_rng(5))
    with pytest.raises(ValueError, match="seeds"):
        sonar.ranges(pose, centres, radii, active, np.array([-1, 2]), 0, -1.0, 0.0)
    with pytest.raises(ValueError, match="counter"):
        sonar.ranges(pose, centres, radii, active, np.array([1, 2]), -3, -1.0, 0.0)


def test_with_kernels_switches_path() -> None:
    sonar = SonarArray(SonarConfig())
    assert sonar.compiled and not sonar.with_kernels(False).compiled
    assert sonar.with_kernels(False).config is sonar.config


@pytest.mark.parametrize("firing", ["simultaneous", "groups"])
def test_remembered_schedule_is_due_sensors(firing: str) -> None:
    cfg = SonarConfig(firing=firing)
    sonar = SonarArray(cfg)
    rng = np.random.default_rng(6)

    def check(t_prev: float, t_now: float) -> None:
        fired, any_fired = sonar._due(t_prev, t_now)
        want = due_sensors(t_prev, t_now, cfg)
        assert np.array_equal(fired, want) and any_fired == bool(want.any())

    for t_prev, dt in zip(
        rng.uniform(-0.1, 3.0, 300), rng.choice([0.0, 0.02, 0.05, 0.13, 0.4], 300), strict=True
    ):
        check(t_prev, t_prev + dt)
    for k in range(200):  # the simulator's clock: t = k dt, the first reading at t = 0
        check(-1.0 if k == 0 else (k - 1) * 0.02, k * 0.02)


def _kernel_args(n: int, seed: int, cfg: SonarConfig) -> tuple:
    """The arguments of ``sonar_rows`` for n seeded worlds, every sensor due."""
    from mecanav.sensing import compiled as sc

    pose, centres, radii, active, seeds = _scene(n, np.random.default_rng(seed))
    return (
        pose, centres, radii, active, seeds, np.uint64(9), np.ones(6, dtype=bool),
        *sc.layout_angles(cfg), sc.sonar_constants(cfg),
    )  # fmt: skip


@pytest.mark.parametrize("name", list(CONFIGS))
def test_threaded_kernel_is_the_serial_one_bit_for_bit(name: str) -> None:
    from mecanav.sensing import compiled as sc

    args = _kernel_args(131, 4, CONFIGS[name])
    serial = np.full((131, 6), -1.0)
    sc.sonar_rows(*args, serial)
    assert np.isfinite(serial).any()
    for n_spans in (1, 2, 3, 7):
        threaded = np.full((131, 6), -1.0)
        sc.sonar_rows_threads(*args, threaded, n_spans)
        assert threaded.tobytes() == serial.tobytes()


def test_threaded_kernel_world_is_independent_of_the_batch() -> None:
    from mecanav.sensing import compiled as sc

    args = _kernel_args(100, 5, CONFIGS["dropout"])
    whole = np.empty((100, 6))
    sc.sonar_rows_threads(*args, whole, 2)
    for lo, hi in ((0, 10), (37, 100), (63, 64)):
        part = tuple(np.ascontiguousarray(a[lo:hi]) for a in args[:5]) + args[5:]
        alone = np.empty((hi - lo, 6))
        sc.sonar_rows_threads(*part, alone, 2)
        assert alone.tobytes() == whole[lo:hi].tobytes()


def test_a_large_batch_on_two_threads_reads_the_serial_ranges(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from mecanav.sensing import compiled as sc
    from mecanav.threads import SHORT_MIN_WORLDS, set_kernel_threads

    sonar, n = SonarArray(SonarConfig(dropout_prob=0.1)), SHORT_MIN_WORLDS
    pose, centres, radii, active, seeds = _scene(n, np.random.default_rng(8))
    calls = []
    threaded = sc.sonar_rows_threads
    monkeypatch.setattr(sc, "sonar_rows_threads", lambda *a: calls.append(a[-1]) or threaded(*a))
    try:
        set_kernel_threads(2)
        two, _ = sonar.ranges(pose, centres, radii, active, seeds, 3, -1.0, 0.0)
        set_kernel_threads(1)
        one, _ = sonar.ranges(pose, centres, radii, active, seeds, 3, -1.0, 0.0)
    finally:
        set_kernel_threads(None)
    assert calls == [2]
    assert two.tobytes() == one.tobytes()
