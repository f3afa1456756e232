"""Closed-form geometry of the wire model: closest points and approaching segments.

Link i is the segment p_i -> p_{i+1}; a point on it is p_i + s (p_{i+1} - p_i),
s in [0, 1]. All functions work on every link at once (arrays of shape (L, ...)).
Positions in world [m], velocities in world [m/s].
"""

from __future__ import annotations

import numpy as np

#: Distances below this are treated as zero: the direction to the obstacle is undefined [m].
ZERO_DISTANCE = 1e-12


def segment_parameter(points: np.ndarray, obstacle: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Parameter s in [lower, upper] of the point of each link closest to ``obstacle``.

    The squared distance is convex in s, so the constrained minimum is the
    projection onto the line clamped to the interval.

    Args:
        points: wire points, (L + 1, 3) [m].
        obstacle: obstacle centre, (3,) [m].
        lower, upper: interval per link, (L,) [-].
    """
    start = points[:-1]
    edge = points[1:] - start
    length2 = np.einsum("ij,ij->i", edge, edge)
    proj = np.einsum("ij,ij->i", obstacle - start, edge)
    s = np.divide(proj, length2, out=np.zeros_like(proj), where=length2 > 0)
    return np.clip(s, lower, upper)


def points_at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Point at parameter s on each link, (L, 3) [m]."""
    return points[:-1] + s[:, None] * (points[1:] - points[:-1])


def closest_points(points: np.ndarray, obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of each whole link to ``obstacle``: (s (L,), distance (L,) [m])."""
    n = len(points) - 1
    s = segment_parameter(points, obstacle, np.zeros(n), np.ones(n))
    return s, np.linalg.norm(obstacle - points_at(points, s), axis=1)


def approaching_intervals(
    points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Part of each link that moves toward ``obstacle``.

    The approach rate f(s) = (o - p(s)) . v(s) has the sign of the velocity of
    p(s) toward o. On a rigid link (p_{i+1} - p_i) . (v_{i+1} - v_i) = 0, so f is
    linear in s and its root is f(0) / (f(0) - f(1)). As in the paper, an end
    approaches when its rate is strictly positive.

    Returns:
        (lower, upper, approaching): interval bounds (L,) and a mask of the links
        with a non-empty approaching part.
    """
    rate = np.einsum("ij,ij->i", obstacle - points, velocities)
    f0, f1 = rate[:-1], rate[1:]
    pos0, pos1 = f0 > 0, f1 > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.clip(f0 / (f0 - f1), 0.0, 1.0)
    lower = np.where(pos0, 0.0, root)
    upper = np.where(pos1, 1.0, root)
    return lower, upper, pos0 | pos1


def approaching_point(
    points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray
) -> tuple[int, float, float] | None:
    """The approaching point for one obstacle (paper Fig. 1).

    It is the point closest to the obstacle among the parts of the links that
    move toward it.

    Returns:
        (link index 0-based, s, distance [m]), or None when no point approaches.
    """
    lower, upper, approaching = approaching_intervals(points, velocities, obstacle)
    if not approaching.any():
        return None
    s = segment_parameter(points, obstacle, lower, upper)
    dist = np.linalg.norm(obstacle - points_at(points, s), axis=1)
    dist = np.where(approaching & (dist > ZERO_DISTANCE), dist, np.inf)
    link = int(np.argmin(dist))
    if not np.isfinite(dist[link]):
        return None
    return link, float(s[link]), float(dist[link])


def point_jacobian(jacobians: np.ndarray, link: int, s: float) -> np.ndarray:
    """Jacobian of p(s) on ``link``: J_i + s (J_{i+1} - J_i), exact on a rigid link (3, nv)."""
    return jacobians[link] + s * (jacobians[link + 1] - jacobians[link])
