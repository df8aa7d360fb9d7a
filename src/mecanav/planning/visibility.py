"""Exact shortest path between two points around circular obstacles (tangent visibility graph).

A shortest path among discs is made of straight segments tangent to the discs and arcs along
their boundaries. The graph built here has as nodes the start, the goal and every tangent point
(point-circle tangents from start and goal, outer and inner bitangents between every pair of
circles); its edges are the tangent segments that enter no disc and the arcs between angularly
adjacent tangent points of one circle that run inside no other disc. Dijkstra on it gives the
exact length. Overlapping discs are handled: tangent points strictly inside another disc are
dropped, and outer bitangents bridge the notch between two overlapping discs.

The circles passed here are already inflated (obstacle radius + robot radius + clearance), so
the path is that of the robot centre.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

_REL_TOL = 1e-9
"""Relative tolerance for 'on the boundary' tests (touching a disc is allowed)."""
_MIN_EDGE_M = 1e-12
"""Zero-length edges get this weight so the sparse graph keeps them [m]."""


@dataclass(frozen=True)
class _Graph:
    """Tangent visibility graph: node positions and edges (at most one per node pair)."""

    nodes: np.ndarray
    """(N, 2) node positions; node 0 is the start, node 1 the goal."""
    edges: np.ndarray
    """(E, 2) node pairs (u, v)."""
    weights: np.ndarray
    """(E,) edge lengths [m]."""
    arcs: np.ndarray
    """(E, 3) for arc edges (circle index, angle at u [rad], signed sweep u -> v [rad]);
    circle index -1 for straight segments."""


def _as_circles(circles: np.ndarray) -> np.ndarray:
    """Validate circles as a (K, 3) array of x, y, radius with radius > 0."""
    c = np.asarray(circles, dtype=float).reshape(-1, 3)
    if np.any(c[:, 2] <= 0.0) or not np.all(np.isfinite(c)):
        raise ValueError("circles: need finite rows (x, y, radius) with radius > 0")
    return c


def _check_outside(point: np.ndarray, circles: np.ndarray, name: str) -> None:
    """Raise ValueError if the point lies strictly inside any circle."""
    d = np.hypot(*(point[None, :] - circles[:, :2]).T)
    inside = np.flatnonzero(d < circles[:, 2] * (1.0 - _REL_TOL))
    if inside.size:
        k = int(inside[0])
        raise ValueError(
            f"{name}: {point.tolist()} is inside inflated circle {k} "
            f"(centre {circles[k, :2].tolist()}, radius {circles[k, 2]:.3f} m, "
            f"distance {d[k]:.3f} m); no collision-free path exists"
        )


def segment_point_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Exact distance from points p to segments [a, b], broadcasting over leading axes.

    Args:
        a: Segment starts (..., 2).
        b: Segment ends (..., 2).
        p: Points (..., 2).

    Returns:
        Distances (...) [m].
    """
    ab = b - a
    ap = p - a
    den = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum(ap * ab, axis=-1) / np.where(den > 0.0, den, 1.0), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def _segments_clear(a: np.ndarray, b: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """(S,) True where segment [a_s, b_s] enters no disc's interior (touching allowed)."""
    d = segment_point_distance(a[:, None, :], b[:, None, :], circles[None, :, :2])
    return np.all(d >= circles[None, :, 2] * (1.0 - _REL_TOL), axis=1)


def _points_outside(p: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """(N,) True where point p_n lies strictly inside no disc."""
    d = np.linalg.norm(p[:, None, :] - circles[None, :, :2], axis=-1)
    return np.all(d >= circles[None, :, 2] * (1.0 - _REL_TOL), axis=1)


def _point_tangents(p: np.ndarray, circles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both tangent points from p to every circle: positions (2K, 2) and circle indices (2K,)."""
    rel = p[None, :] - circles[:, :2]
    d = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), circles[:, 2])
    beta = np.arctan2(rel[:, 1], rel[:, 0])
    alpha = np.arccos(np.clip(circles[:, 2] / d, -1.0, 1.0))
    ang = np.concatenate([beta + alpha, beta - alpha])
    k = np.tile(np.arange(circles.shape[0]), 2)
    pts = circles[k, :2] + circles[k, 2:3] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return pts, k


def _bitangents(circles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Outer and inner bitangents of every circle pair that has them.

    Returns:
        Tangent points on the first circle (T, 2), on the second (T, 2), and the circle indices
        (T,) and (T,).
    """
    i, j = np.triu_indices(circles.shape[0], k=1)
    ci, cj = circles[i], circles[j]
    rel = cj[:, :2] - ci[:, :2]
    d = np.hypot(rel[:, 0], rel[:, 1])
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    starts, ends, first, second = [], [], [], []
    for sign in (1.0, -1.0):  # +1: outer (same side), -1: inner (crossing)
        cos_a = (ci[:, 2] - sign * cj[:, 2]) / np.where(d > 0.0, d, 1.0)
        ok = (d > 0.0) & (np.abs(cos_a) < 1.0)
        alpha = np.arccos(np.clip(cos_a, -1.0, 1.0))
        for side in (1.0, -1.0):
            n = np.stack([np.cos(theta + side * alpha), np.sin(theta + side * alpha)], axis=1)
            starts.append((ci[:, :2] + ci[:, 2:3] * n)[ok])
            ends.append((cj[:, :2] + sign * cj[:, 2:3] * n)[ok])
            first.append(i[ok])
            second.append(j[ok])
    return (
        np.concatenate(starts),
        np.concatenate(ends),
        np.concatenate(first),
        np.concatenate(second),
    )


def _blocked_intervals(circles: np.ndarray, k: int) -> list[tuple[float, float]]:
    """Angular intervals (centre, half-width) [rad] of circle k's boundary inside other discs."""
    c = circles[k]
    rel = circles[:, :2] - c[:2]
    d = np.hypot(rel[:, 0], rel[:, 1])
    others = np.arange(circles.shape[0]) != k
    overlap = others & (d < (c[2] + circles[:, 2]) * (1.0 - _REL_TOL))
    overlap &= d + circles[:, 2] > c[2]  # a disc inside circle k does not touch its boundary
    out = []
    for m in np.flatnonzero(overlap):
        if d[m] + c[2] <= circles[m, 2]:
            out.append((0.0, np.pi))  # circle k lies inside disc m
            continue
        cos_h = (c[2] ** 2 + d[m] ** 2 - circles[m, 2] ** 2) / (2.0 * c[2] * d[m])
        half = float(np.arccos(np.clip(cos_h, -1.0, 1.0)))
        out.append((float(np.arctan2(rel[m, 1], rel[m, 0])), half))
    return out


def _arc_clear(a0: float, sweep: float, blocked: list[tuple[float, float]]) -> bool:
    """True if the arc from angle a0 sweeping `sweep` >= 0 [rad] avoids every blocked interval."""
    for centre, half in blocked:
        start = np.mod(centre - half - a0, 2.0 * np.pi)  # interval start, relative to a0
        if start < sweep or start + 2.0 * half > 2.0 * np.pi:
            return False
    return True


def _arc_edges(nodes: np.ndarray, circle_of: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Arcs between angularly adjacent nodes of each circle that stay in free space.

    Returns:
        (A, 5) rows (u, v, circle, angle at u [rad], sweep u -> v >= 0 [rad]).
    """
    rows = []
    for k in range(circles.shape[0]):
        ids = np.flatnonzero(circle_of == k)
        if ids.size < 2:
            continue
        rel = nodes[ids] - circles[k, :2]
        ang = np.arctan2(rel[:, 1], rel[:, 0])
        order = np.argsort(ang)
        ids, ang = ids[order], ang[order]
        sweeps = np.diff(np.append(ang, ang[0] + 2.0 * np.pi))
        blocked = _blocked_intervals(circles, k)
        for m in range(ids.size):
            if _arc_clear(float(ang[m]), float(sweeps[m]), blocked):
                rows.append((ids[m], ids[(m + 1) % ids.size], k, ang[m], sweeps[m]))
    return np.array(rows, dtype=float).reshape(-1, 5)


def _unique_edges(
    u: np.ndarray, v: np.ndarray, w: np.ndarray, arcs: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep the shortest edge of each unordered node pair (sparse matrices would sum them)."""
    key = np.minimum(u, v) * n + np.maximum(u, v)
    order = np.lexsort((w, key))
    _, first = np.unique(key[order], return_index=True)
    keep = order[first]
    return np.stack([u[keep], v[keep]], axis=1), w[keep], arcs[keep]


def _build_graph(start: np.ndarray, goal: np.ndarray, circles: np.ndarray) -> _Graph:
    """Nodes (start, goal, tangent points) and clear edges of the tangent visibility graph."""
    k = circles.shape[0]
    ps, ks = _point_tangents(start, circles)
    pg, kg = _point_tangents(goal, circles)
    b1, b2, i1, i2 = _bitangents(circles)
    nodes = np.concatenate([start[None], goal[None], ps, pg, b1, b2])
    circle_of = np.concatenate([[-1, -1], ks, kg, i1, i2])
    n_s, n_b = 2 * k, b1.shape[0]
    first_b = 2 + 2 * n_s
    seg_u = np.concatenate([[0], np.zeros(n_s, int), np.ones(n_s, int), first_b + np.arange(n_b)])
    seg_v = np.concatenate(
        [[1], 2 + np.arange(n_s), 2 + n_s + np.arange(n_s), first_b + n_b + np.arange(n_b)]
    )
    valid = _points_outside(nodes, circles)
    keep = valid[seg_u] & valid[seg_v]
    keep[keep] = _segments_clear(nodes[seg_u[keep]], nodes[seg_v[keep]], circles)
    seg_u, seg_v = seg_u[keep], seg_v[keep]
    seg_w = np.linalg.norm(nodes[seg_u] - nodes[seg_v], axis=1)
    arc = _arc_edges(nodes, np.where(valid, circle_of, -1), circles)
    arc_u, arc_v, arc_k = arc[:, 0].astype(int), arc[:, 1].astype(int), arc[:, 2].astype(int)
    u = np.concatenate([seg_u, arc_u])
    v = np.concatenate([seg_v, arc_v])
    w = np.concatenate([seg_w, circles[arc_k, 2] * arc[:, 4]])
    meta = np.concatenate([np.tile([-1.0, 0.0, 0.0], (seg_u.size, 1)), arc[:, 2:]])
    edges, weights, meta = _unique_edges(u, v, w, meta, nodes.shape[0])
    return _Graph(nodes=nodes, edges=edges, weights=weights, arcs=meta)


def _solve(start: np.ndarray, goal: np.ndarray, circles: np.ndarray) -> tuple[_Graph, float, list]:
    """Shortest route on the graph: graph, length [m] and node sequence (empty if unreachable)."""
    from scipy.sparse import coo_matrix  # scipy.sparse loads only when a plan is made
    from scipy.sparse.csgraph import dijkstra

    graph = _build_graph(start, goal, circles)
    n = graph.nodes.shape[0]
    w = np.maximum(graph.weights, _MIN_EDGE_M)
    mat = coo_matrix((w, (graph.edges[:, 0], graph.edges[:, 1])), shape=(n, n)).tocsr()
    dist, pred = dijkstra(mat, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return graph, float("inf"), []
    route = [1]
    while route[-1] != 0:
        route.append(int(pred[route[-1]]))
    route.reverse()
    length = sum(graph.weights[_edge_index(graph, u, v)] for u, v in itertools.pairwise(route))
    return graph, float(length), route


def _edge_index(graph: _Graph, u: int, v: int) -> int:
    """Index of the edge joining nodes u and v."""
    e = graph.edges
    match = ((e[:, 0] == u) & (e[:, 1] == v)) | ((e[:, 0] == v) & (e[:, 1] == u))
    return int(np.flatnonzero(match)[0])


def _prepare(start: np.ndarray, goal: np.ndarray, circles: np.ndarray) -> tuple:
    """Validate inputs; returns start (2,), goal (2,), circles (K, 3)."""
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    circles = _as_circles(circles)
    _check_outside(start, circles, "start")
    _check_outside(goal, circles, "goal")
    return start, goal, circles


def shortest_path_length(start: np.ndarray, goal: np.ndarray, circles: np.ndarray) -> float:
    """Exact length of the shortest path from start to goal that enters no disc.

    Args:
        start: Start point (2,) [m].
        goal: Goal point (2,) [m].
        circles: Discs (K, 3) rows (x, y, radius) [m], already inflated by the robot radius and
            any clearance.

    Returns:
        The length [m]; inf if the goal cannot be reached.

    Raises:
        ValueError: If start or goal lies inside a disc, or a radius is not positive.
    """
    start, goal, circles = _prepare(start, goal, circles)
    if circles.shape[0] == 0 or _segments_clear(start[None], goal[None], circles)[0]:
        return float(np.linalg.norm(goal - start))
    return _solve(start, goal, circles)[1]


def shortest_path(
    start: np.ndarray, goal: np.ndarray, circles: np.ndarray, arc_step_rad: float = 0.05
) -> np.ndarray:
    """Shortest path from start to goal around discs, as a polyline with arcs sampled.

    Args:
        start: Start point (2,) [m].
        goal: Goal point (2,) [m].
        circles: Discs (K, 3) rows (x, y, radius) [m], already inflated.
        arc_step_rad: Largest angle between consecutive samples on an arc [rad].

    Returns:
        Polyline (M, 2) [m] from start to goal; empty (0, 2) if the goal cannot be reached.
        Arc samples lie on the circles, so the chords between them cut slightly inside.

    Raises:
        ValueError: If start or goal lies inside a disc, or a radius is not positive.
    """
    start, goal, circles = _prepare(start, goal, circles)
    if circles.shape[0] == 0 or _segments_clear(start[None], goal[None], circles)[0]:
        return np.stack([start, goal])
    graph, length, route = _solve(start, goal, circles)
    if not np.isfinite(length):
        return np.zeros((0, 2))
    pieces = [graph.nodes[route[:1]]]
    for u, v in itertools.pairwise(route):
        e = _edge_index(graph, u, v)
        k, a0, sweep = graph.arcs[e]
        if k < 0:
            pieces.append(graph.nodes[[v]])
            continue
        if graph.edges[e, 0] != u:  # traversed backwards
            a0, sweep = a0 + sweep, -sweep
        arc = _sample_arc(circles[int(k)], a0, sweep, arc_step_rad)
        arc[-1] = graph.nodes[v]
        pieces.append(arc)
    return np.concatenate(pieces)


def _sample_arc(circle: np.ndarray, a0: float, sweep: float, step_rad: float) -> np.ndarray:
    """Points on the arc after its start, up to and including its end, shape (n, 2)."""
    n = max(1, int(np.ceil(abs(sweep) / step_rad)))
    ang = a0 + sweep * np.arange(1, n + 1) / n
    return circle[:2] + circle[2] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
