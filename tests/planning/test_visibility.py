"""Exact shortest paths around discs: hand-computed cases and an independent dense-graph check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from mecanav.planning.visibility import (
    segment_point_distance,
    shortest_path,
    shortest_path_length,
)


def one_circle_length(d: float, r: float) -> float:
    """Start and goal at distance d either side of a disc of radius r centred between them.

    Tangent from the start: sqrt(d² - r²), touching at angle arccos(r/d) from the start's
    direction as seen from the centre; the same at the goal; the arc between the two tangent
    points spans π - 2·arccos(r/d).
    """
    return 2.0 * np.sqrt(d**2 - r**2) + r * (np.pi - 2.0 * np.arccos(r / d))


def two_circle_length(d: float, s: float, r: float) -> float:
    """Start (-d, 0), goal (d, 0), equal discs radius r at (±s, 0) (overlapping when s < r).

    Tangent from the start to the left disc (distance D = d - s), arc up to its top
    (π/2 - arccos(r/D)), the outer bitangent y = r of length 2s, then the mirror image.
    """
    big_d = d - s
    return 2.0 * np.sqrt(big_d**2 - r**2) + 2.0 * r * (np.pi / 2 - np.arccos(r / big_d)) + 2 * s


def polyline_length(p: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def dense_graph_length(start, goal, circles: np.ndarray, n: int = 96) -> float:
    """Independent upper bound: visibility graph over circumscribed n-gons of the discs.

    Every edge of this graph is a segment outside every open disc, so the result is the length
    of a feasible path and can only exceed the exact optimum, by about π²/(3n²) per arc.
    """
    ang = 2.0 * np.pi * np.arange(n) / n
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) / np.cos(np.pi / n)
    verts = (circles[:, None, :2] + circles[:, None, 2:3] * ring[None]).reshape(-1, 2)
    pts = np.vstack([start, goal, verts])
    inside = np.linalg.norm(pts[:, None] - circles[None, :, :2], axis=-1) < circles[:, 2]
    pts = pts[~inside.any(axis=1)]  # start and goal are outside, so they stay rows 0 and 1
    i, j = np.triu_indices(pts.shape[0], k=1)
    d = segment_point_distance(pts[i, None], pts[j, None], circles[None, :, :2])
    ok = np.all(d >= circles[None, :, 2] * (1.0 - 1e-9), axis=1)
    w = np.linalg.norm(pts[i[ok]] - pts[j[ok]], axis=1)
    mat = coo_matrix((w, (i[ok], j[ok])), shape=(pts.shape[0],) * 2).tocsr()
    return float(dijkstra(mat, directed=False, indices=0)[1])


@pytest.mark.parametrize(("d", "r"), [(3.0, 1.0), (5.0, 0.85), (1.2, 1.0), (10.0, 0.1)])
def test_one_circle_in_the_way(d: float, r: float) -> None:
    got = shortest_path_length([-d, 0.0], [d, 0.0], [[0.0, 0.0, r]])
    assert got == pytest.approx(one_circle_length(d, r), rel=1e-12)
    # rotating and translating the scene changes nothing
    c, s = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -s], [s, c]])
    shift = np.array([2.0, -1.0])
    got = shortest_path_length(rot @ [-d, 0.0] + shift, rot @ [d, 0.0] + shift, [[*shift, r]])
    assert got == pytest.approx(one_circle_length(d, r), rel=1e-12)


def test_circle_not_in_the_way_gives_straight_line() -> None:
    assert shortest_path_length([0, 0], [10, 0], [[5.0, 2.0, 1.0]]) == 10.0
    assert shortest_path_length([0, 0], [10, 0], [[5.0, 1.0, 1.0]]) == 10.0  # touching is allowed
    assert shortest_path_length([0, 0], [3, 4], np.zeros((0, 3))) == 5.0
    np.testing.assert_array_equal(
        shortest_path([0, 0], [10, 0], [[5.0, 2.0, 1.0]]), [[0, 0], [10, 0]]
    )


@pytest.mark.parametrize(("d", "s", "r"), [(5.0, 2.0, 1.0), (4.0, 0.5, 1.0), (4.0, 0.9, 0.95)])
def test_two_circles_separate_and_overlapping(d: float, s: float, r: float) -> None:
    got = shortest_path_length([-d, 0.0], [d, 0.0], [[-s, 0.0, r], [s, 0.0, r]])
    assert got == pytest.approx(two_circle_length(d, s, r), rel=1e-12)


def test_gap_between_two_circles_is_used() -> None:
    """Two discs above and below the line leave a gap: the straight line passes."""
    circles = [[5.0, 1.2, 1.0], [5.0, -1.2, 1.0]]
    assert shortest_path_length([0, 0], [10, 0], circles) == 10.0
    closed = [[5.0, 0.9, 1.0], [5.0, -0.9, 1.0]]  # overlapping: must go round the pair
    assert shortest_path_length([0, 0], [10, 0], closed) > 10.0 + 0.1


@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_dense_graph_on_random_overlapping_maps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    start, goal = np.array([0.0, 0.0]), np.array([6.0, 0.5])
    while True:
        k = int(rng.integers(2, 6))
        circles = np.column_stack(
            [rng.uniform(1.0, 5.0, k), rng.uniform(-1.0, 1.5, k), rng.uniform(0.3, 0.9, k)]
        )
        ends = np.linalg.norm(np.stack([start, goal])[:, None] - circles[None, :, :2], axis=-1)
        if np.all(ends > circles[:, 2] + 0.05):
            break
    exact = shortest_path_length(start, goal, circles)
    approx = dense_graph_length(start, goal, circles)
    assert exact <= approx + 1e-9
    assert approx <= exact * (1.0 + 5e-4)
    assert shortest_path_length(goal, start, circles) == pytest.approx(exact, rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_polyline_is_feasible_and_as_long_as_the_length(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    circles = np.column_stack(
        [rng.uniform(1.0, 9.0, 8), rng.uniform(-1.5, 1.5, 8), rng.uniform(0.5, 0.85, 8)]
    )
    start, goal = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    exact = shortest_path_length(start, goal, circles)
    step = 0.02
    path = shortest_path(start, goal, circles, arc_step_rad=step)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    # chords of sampled arcs are slightly shorter and sag inside by at most r (1 - cos(step/2))
    assert exact * (1.0 - 1e-4) <= polyline_length(path) <= exact + 1e-9
    d = segment_point_distance(path[:-1, None], path[1:, None], circles[None, :, :2])
    assert np.all(d >= circles[:, 2] * np.cos(step / 2.0) - 1e-9)


def test_start_or_goal_inside_a_disc_raises() -> None:
    with pytest.raises(ValueError, match=r"start.*inside inflated circle 0"):
        shortest_path_length([0.2, 0.0], [5.0, 0.0], [[0.0, 0.0, 0.5]])
    with pytest.raises(ValueError, match=r"goal.*inside inflated circle 1"):
        shortest_path([0.0, 0.0], [5.0, 0.0], [[2.0, 3.0, 0.5], [5.0, 0.1, 0.5]])
    with pytest.raises(ValueError, match="radius"):
        shortest_path_length([0.0, 0.0], [5.0, 0.0], [[2.0, 0.0, -0.5]])


def test_start_on_a_boundary_is_allowed() -> None:
    got = shortest_path_length([-1.0, 0.0], [3.0, 0.0], [[0.0, 0.0, 1.0]])
    # half way round the unit disc is not needed: tangent from the goal, arc from the start
    d = 3.0
    expected = np.sqrt(d**2 - 1.0) + (np.pi - np.arccos(1.0 / d))
    assert got == pytest.approx(expected, rel=1e-9)


def test_unreachable_goal_is_infinite() -> None:
    ang = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    ring = np.column_stack([3.0 * np.cos(ang), 3.0 * np.sin(ang), np.full(12, 1.0)])
    assert shortest_path_length([-6.0, 0.0], [0.0, 0.0], ring) == np.inf
    assert shortest_path([-6.0, 0.0], [0.0, 0.0], ring).shape == (0, 2)
    # a ring with a gap lets the path in
    assert np.isfinite(shortest_path_length([-6.0, 0.0], [0.0, 0.0], ring[1:]))
