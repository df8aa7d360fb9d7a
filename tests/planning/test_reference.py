"""Reference paths: timing, continuity, corner blending, the paper's lengths."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.planning.paths import NAMED_PATHS, QUESTION_MARK_1, QUESTION_MARK_2
from mecanav.planning.reference import TimedPolyline


@pytest.mark.parametrize(
    ("path", "length", "duration"),
    [(QUESTION_MARK_1, 10.267, 37.17), (QUESTION_MARK_2, 10.98, 38.88)],
)
def test_paper_paths_have_the_paper_lengths(path, length: float, duration: float) -> None:
    assert path.length_m == pytest.approx(length, abs=1e-9)
    ref = TimedPolyline(np.asarray(path.points_m), path.speed_for(0.5), blend_s=0.5)
    assert ref.duration_s == pytest.approx(duration)
    seg = np.diff(np.asarray(path.points_m), axis=0)
    dots = np.sum(seg[:-1] * seg[1:], axis=1)
    np.testing.assert_allclose(dots, 0.0, atol=1e-12)  # every corner is 90°


def test_starts_and_ends_at_rest_on_the_vertices() -> None:
    ref = TimedPolyline(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]), speed_m_s=0.5)
    s = ref.sample(np.array([0.0, ref.duration_s, ref.duration_s + 5]))
    np.testing.assert_allclose(s.pose[0, :2], [0, 0], atol=1e-12)
    np.testing.assert_allclose(s.pose[1:, :2], [[2, 1], [2, 1]], atol=1e-12)
    np.testing.assert_allclose(s.velocity[[0, 1, 2]], 0.0, atol=1e-12)


def test_velocity_and_acceleration_are_derivatives() -> None:
    ref = TimedPolyline(np.asarray(QUESTION_MARK_1.points_m), speed_m_s=0.3)
    t = np.linspace(0.01, ref.duration_s - 0.01, 4000)
    h = 1e-5
    s, sp, sm = ref.sample(t), ref.sample(t + h), ref.sample(t - h)
    dpose = sp.pose - sm.pose
    dpose[:, 2] = np.angle(np.exp(1j * dpose[:, 2]))
    np.testing.assert_allclose(dpose / (2 * h), s.velocity, atol=1e-6)
    np.testing.assert_allclose((sp.velocity - sm.velocity) / (2 * h), s.acceleration, atol=1e-4)


def test_corner_cut_is_small_and_timing_exact() -> None:
    speed, blend = 0.3, 0.5
    ref = TimedPolyline(
        np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]]), speed_m_s=speed, blend_s=blend
    )
    t_corner = blend / 2 + 3.0 / speed
    s = ref.sample(np.array([t_corner, t_corner + 1.0]))
    cut = np.hypot(s.pose[0, 0] - 3.0, s.pose[0, 1])
    assert cut < speed * np.sqrt(2) * blend / 8 + 1e-9
    np.testing.assert_allclose(s.pose[1, :2], [3.0, 1.0 * speed], atol=1e-12)


def test_heading_follows_the_path_or_stays_fixed() -> None:
    pts = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
    tangent = TimedPolyline(pts, speed_m_s=0.3)
    s = tangent.sample(np.array([1.0, tangent.duration_s]))
    np.testing.assert_allclose(s.pose[:, 2], [0.0, np.pi / 2], atol=1e-12)
    fixed = TimedPolyline(pts, speed_m_s=0.3, heading="fixed", fixed_heading_rad=0.4)
    np.testing.assert_allclose(fixed.sample(np.linspace(0, 20, 7)).pose[:, 2], 0.4)


@pytest.mark.parametrize(
    "bad",
    [
        dict(points_m=[[0, 0]]),
        dict(speed_m_s=0.0),
        dict(points_m=[[0, 0], [0, 0]]),
        dict(heading="up"),
    ],
)
def test_bad_references_raise(bad: dict) -> None:
    args = dict(points_m=[[0, 0], [1, 0]], speed_m_s=0.3) | bad
    with pytest.raises(ValueError):
        TimedPolyline(np.asarray(args.pop("points_m"), dtype=float), **args)


def test_named_paths_registry() -> None:
    assert set(NAMED_PATHS) == {"question_mark_1", "question_mark_2"}


@pytest.mark.parametrize("path", [QUESTION_MARK_1, QUESTION_MARK_2])
def test_a_time_sampled_alone_equals_it_sampled_with_others(path) -> None:
    """Bit for bit, so that world i of a batch sees the reference it sees alone."""
    ref = TimedPolyline(path.points_m, speed_m_s=0.28)
    t = np.random.default_rng(0).uniform(-1.0, ref.duration_s + 2.0, 300)
    together = ref.sample(t)
    for i in range(0, 300, 7):
        alone = ref.sample(t[i])
        for a, b in zip(
            (alone.pose, alone.velocity, alone.acceleration),
            (together.pose, together.velocity, together.acceleration),
            strict=True,
        ):
            assert a.tobytes() == b[i : i + 1].tobytes()
        pair = ref.sample(t[[i, (i + 1) % 300]])
        assert pair.pose[:1].tobytes() == together.pose[i : i + 1].tobytes()
