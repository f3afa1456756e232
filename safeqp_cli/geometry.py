"""Closed-form geometry of the wire model: closest points and approaching segments.

Link i is the segment p_i -> p_{i+1}; a point on it is p_i + s (p_{i+1} - p_i),
s in [0, 1]. All functions work on every link at once (arrays of shape (L, ...)).
Positions in world [m], velocities in world [m/s].
"""

from __future__ import annotations

import numpy as np

#: Distances below this are treated as zero: the direction to the obstacle is undefined [m].
ZERO_DISTANCE = 1e-12


def projection_parameter(points: np.ndarray, obstacle: np.ndarray) -> np.ndarray:
    """Unclamped parameter s of the projection of ``obstacle`` on each link's line, (L,).

    The squared distance to a link is convex in s, so its minimum over any interval
    is this projection clamped to the interval. A zero-length link gives s = 0.
    """
    edge = points[1:] - points[:-1]
    length2 = (edge * edge).sum(1)
    proj = ((obstacle - points[:-1]) * edge).sum(1)
    safe = length2 > 0
    return np.where(safe, proj / np.where(safe, length2, 1.0), 0.0)


def segment_parameter(points: np.ndarray, obstacle: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Parameter s in [lower, upper] of the point of each link closest to ``obstacle``.

    Args:
        points: wire points, (L + 1, 3) [m].
        obstacle: obstacle centre, (3,) [m].
        lower, upper: interval per link, (L,) [-].
    """
    return np.minimum(np.maximum(projection_parameter(points, obstacle), lower), upper)


def points_at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Point at parameter s on each link, (L, 3) [m]."""
    return points[:-1] + s[:, None] * (points[1:] - points[:-1])


def _distances(points: np.ndarray, obstacle: np.ndarray, s: np.ndarray) -> np.ndarray:
    diff = obstacle - points_at(points, s)
    return np.sqrt((diff * diff).sum(1))


def closest_points(points: np.ndarray, obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of each whole link to ``obstacle``: (s (L,), distance (L,) [m])."""
    s = np.minimum(np.maximum(projection_parameter(points, obstacle), 0.0), 1.0)
    return s, _distances(points, obstacle, s)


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
    rate = ((obstacle - points) * velocities).sum(1)
    f0, f1 = rate[:-1], rate[1:]
    pos0, pos1 = f0 > 0, f1 > 0
    # Where exactly one end approaches, f0 - f1 is non-zero; elsewhere the root is unused.
    denom = np.where(pos0 != pos1, f0 - f1, 1.0)
    root = np.minimum(np.maximum(f0 / denom, 0.0), 1.0)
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
    dist = np.where(approaching, _distances(points, obstacle, s), np.inf)
    # A point at the obstacle itself has no direction toward it.
    dist[dist <= ZERO_DISTANCE] = np.inf
    link = int(dist.argmin())
    if dist[link] == np.inf:
        return None
    return link, float(s[link]), float(dist[link])


def point_jacobian(jacobians: np.ndarray, link: int, s: float) -> np.ndarray:
    """Jacobian of p(s) on ``link``: J_i + s (J_{i+1} - J_i), exact on a rigid link (3, nv)."""
    return jacobians[link] + s * (jacobians[link + 1] - jacobians[link])
