"""Closed-form geometry of the wire model: closest points and approaching segments.

Link i is the segment p_i -> p_{i+1}; a point on it is p_i + s (p_{i+1} - p_i),
s in [0, 1]. Positions in world [m], velocities in world [m/s].

The per-link work runs on Python floats: for the handful of links of a manipulator
this is several times faster than numpy calls on arrays of six elements.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: Distances below this are treated as zero: the direction to the obstacle is undefined [m].
ZERO_DISTANCE = 1e-12


def nearest_on_segment(a, b, o, lower: float, upper: float) -> tuple[float, float, tuple[float, float, float]]:
    """(s, distance, o - p(s)) of the point p(s) = a + s (b - a), s in [lower, upper], nearest to o.

    The squared distance is convex in s, so the constrained minimum is the
    projection onto the line clamped to the interval (s = lower on a zero-length link).
    """
    return _nearest((b[0] - a[0], b[1] - a[1], b[2] - a[2]), (o[0] - a[0], o[1] - a[1], o[2] - a[2]), lower, upper)


def _nearest(edge, offset, lower: float, upper: float) -> tuple[float, float, tuple[float, float, float]]:
    """``nearest_on_segment`` from the link's edge b - a and the obstacle's offset o - a [m]."""
    ex, ey, ez = edge
    rx, ry, rz = offset
    length2 = ex * ex + ey * ey + ez * ez
    s = (rx * ex + ry * ey + rz * ez) / length2 if length2 > 0.0 else lower
    s = lower if s < lower else (upper if s > upper else s)
    dx, dy, dz = rx - s * ex, ry - s * ey, rz - s * ez
    return s, math.sqrt(dx * dx + dy * dy + dz * dz), (dx, dy, dz)


def _edges(pts: list) -> list[tuple[float, float, float]]:
    """p_{i+1} - p_i of every link of the wire points ``pts`` (a list) [m]."""
    return [(bx - ax, by - ay, bz - az) for (ax, ay, az), (bx, by, bz) in zip(pts, pts[1:])]


def _offsets(pts: list, o) -> list[tuple[float, float, float]]:
    """o - p_i of every wire point [m]."""
    ox, oy, oz = o
    return [(ox - x, oy - y, oz - z) for x, y, z in pts]


def _approach_interval(f0: float, f1: float) -> tuple[float, float] | None:
    """Sub-interval of [0, 1] where the linear rate f(s) = f0 + s (f1 - f0) approaches.

    As in the paper, an end approaches when its rate is strictly positive; where one
    end approaches and the other does not, the interval is cut at the root f0 / (f0 - f1).
    """
    if f0 > 0.0:
        return (0.0, 1.0) if f1 > 0.0 else (0.0, min(f0 / (f0 - f1), 1.0))
    if f1 > 0.0:
        return max(f0 / (f0 - f1), 0.0), 1.0
    return None


def _approach_rates(offsets: list, velocities: list) -> list[float]:
    """f = (o - p_i) . v_i at every wire point from ``_offsets``, the sign of p_i's velocity toward o."""
    return [rx * vx + ry * vy + rz * vz for (rx, ry, rz), (vx, vy, vz) in zip(offsets, velocities)]


def points_at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Point at parameter s on each link, (L, 3) [m]."""
    return points[:-1] + s[:, None] * (points[1:] - points[:-1])


def nearest_on_links(pts: list, o) -> list[tuple[float, float, tuple[float, float, float]]]:
    """``nearest_on_segment`` of every whole link (s in [0, 1]) of the wire points ``pts`` (a list)."""
    return _nearest_on_links(_edges(pts), _offsets(pts, o))


def _nearest_on_links(edges: list, offsets: list) -> list[tuple[float, float, tuple[float, float, float]]]:
    return [_nearest(e, r, 0.0, 1.0) for e, r in zip(edges, offsets)]


def closest_points(points: np.ndarray, obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of each whole link to ``obstacle``: (s (L,), distance (L,) [m])."""
    nearest = np.array([n[:2] for n in nearest_on_links(points.tolist(), obstacle.tolist())])
    return nearest[:, 0], nearest[:, 1]


def approaching_intervals(
    points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Part of each link that moves toward ``obstacle``.

    The approach rate f(s) = (o - p(s)) . v(s) has the sign of the velocity of
    p(s) toward o. On a rigid link (p_{i+1} - p_i) . (v_{i+1} - v_i) = 0, so f is
    linear in s and the approaching part is an interval cut at its root.

    Returns:
        (lower, upper, approaching): interval bounds (L,) and a mask of the links
        with a non-empty approaching part (bounds are NaN where it is empty).
    """
    rates = _approach_rates(_offsets(points.tolist(), obstacle.tolist()), velocities.tolist())
    intervals = [_approach_interval(rates[i], rates[i + 1]) for i in range(len(rates) - 1)]
    lower = np.array([iv[0] if iv else np.nan for iv in intervals])
    upper = np.array([iv[1] if iv else np.nan for iv in intervals])
    return lower, upper, np.array([iv is not None for iv in intervals])


class Approach(NamedTuple):
    """The approaching point of one obstacle: on ``link`` (0-based) at ``s``, ``distance`` [m]
    from the obstacle in the unit ``direction`` toward it (world, (3,))."""

    link: int
    s: float
    distance: float
    direction: np.ndarray


def approaching_point(points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray) -> Approach | None:
    """The approaching point for one obstacle (paper Fig. 1).

    It is the point closest to the obstacle among the parts of the links that
    move toward it. Returns None when no point approaches.
    """
    pts = points.tolist()
    edges, offsets = _edges(pts), _offsets(pts, obstacle.tolist())
    return _approach(edges, offsets, velocities.tolist(), _nearest_on_links(edges, offsets))


def _approach(edges: list, offsets: list, velocities: list, whole: list, candidates: list | None = None) -> Approach | None:
    """``approaching_point`` from the ``_edges`` of the wire, the obstacle's ``_offsets`` and the point velocities.

    ``whole`` is ``_nearest_on_links(edges, offsets)``: a link whose two ends both
    approach approaches along all of [0, 1], so its nearest point is the whole link's.
    ``candidates``, when given, receives each link's approaching point as (link, s, distance, o - p).
    """
    rates = _approach_rates(offsets, velocities)
    best = None
    best_distance = math.inf
    for i in range(len(edges)):
        f0, f1 = rates[i], rates[i + 1]
        if f0 > 0.0 and f1 > 0.0:
            s, distance, offset = whole[i]
        else:
            interval = _approach_interval(f0, f1)
            if interval is None:
                continue
            s, distance, offset = _nearest(edges[i], offsets[i], *interval)
        # A point at the obstacle itself has no direction toward it.
        if distance > ZERO_DISTANCE and candidates is not None:
            candidates.append((i, s, distance, offset))
        if ZERO_DISTANCE < distance < best_distance:
            best, best_distance = (i, s, offset), distance
    if best is None:
        return None
    link, s, (dx, dy, dz) = best
    # Float division is numpy's elementwise division, without building an array first.
    return Approach(link, s, best_distance, np.array((dx / best_distance, dy / best_distance, dz / best_distance)))


def approach_candidates(points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray) -> list[Approach]:
    """Each link's approaching point for one obstacle: the nearest point of its approaching part.

    The approaching point of ``approaching_point`` is the nearest of these.
    """
    pts = points.tolist()
    edges, offsets = _edges(pts), _offsets(pts, obstacle.tolist())
    found: list = []
    _approach(edges, offsets, velocities.tolist(), _nearest_on_links(edges, offsets), found)
    return [Approach(i, s, d, np.array(offset) / d) for i, s, d, offset in found]


class WireNearest(NamedTuple):
    """Per obstacle (K lists): ``nearest_on_links`` of each obstacle, its ``approaching_point``, and
    each link's approaching point as (link, s, distance [m], o - p [m]) (``approach_candidates``)."""

    links: list[list[tuple[float, float, tuple[float, float, float]]]]
    approaches: list[Approach | None]
    candidates: list[list[tuple[int, float, float, tuple[float, float, float]]]]


def wire_nearest(points: np.ndarray, velocities: np.ndarray, obstacles: np.ndarray, approach: bool = True) -> WireNearest:
    """Nearest points of every link to each obstacle (K, 3) [m] and its approaching point.

    Contacts and the approaching point need the same per-link nearest points; this
    computes them once for both. ``approach=False`` leaves the approaching points out
    (None, no candidates): ``velocities`` is then not read.
    """
    pts, vels = points.tolist(), velocities.tolist()
    edges = _edges(pts)
    links, approaches, candidates = [], [], []
    for o in np.asarray(obstacles, dtype=float).reshape(-1, 3).tolist():
        offsets = _offsets(pts, o)
        whole = _nearest_on_links(edges, offsets)
        links.append(whole)
        candidates.append([])
        approaches.append(_approach(edges, offsets, vels, whole, candidates[-1]) if approach else None)
    return WireNearest(links, approaches, candidates)


def point_jacobian(jacobians: np.ndarray, link: int, s: float) -> np.ndarray:
    """Jacobian of p(s) on ``link``: J_i + s (J_{i+1} - J_i), exact on a rigid link (3, nv)."""
    return jacobians[link] + s * (jacobians[link + 1] - jacobians[link])
