"""Closed-form geometry of the links: closest points and approaching segments.

Link i is the capsule of radius r_i around its axis, the segment p_i -> p_{i+1}; a point
on the axis is p(s) = p_i + s (p_{i+1} - p_i), s in [0, 1]. Radius 0 is the paper's wire.
Positions in world [m], velocities in world [m/s].

The nearest point of the capsule to an obstacle o is found on the axis: with p(s) the
axis point nearest to o, d_axis = |o - p(s)| and u = (o - p(s)) / d_axis, the surface
point facing o is c = p(s) + r u and its signed distance is d = d_axis - r (< 0: o is
inside the capsule). A per-link nearest point is the tuple (s, d, o - c) with
o - c = d u: for the wire (r = 0) that is (s, d_axis, o - p(s)), the same floats as
without radii. Its direction toward o is (o - c) / d wherever |d| > ZERO_DISTANCE; an
obstacle on the axis itself (d_axis <= ZERO_DISTANCE) has none, and its o - c is zero.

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


def _on_surface(nearest: tuple, radius: float) -> tuple[float, float, tuple[float, float, float]]:
    """(s, d, o - c) of the capsule surface point c = p(s) + r u facing o, from the axis point's
    ``_nearest`` (s, d_axis, o - p(s)): d = d_axis - r and o - c = (d / d_axis) (o - p(s)) = d u.

    r = 0 returns the axis point's floats (d / d_axis = 1 exactly). An obstacle on the axis
    (d_axis <= ZERO_DISTANCE) has no direction u: o - c is zero there.
    """
    s, axis_distance, (dx, dy, dz) = nearest
    distance = axis_distance - radius
    if axis_distance <= ZERO_DISTANCE:
        return s, distance, (0.0, 0.0, 0.0)
    scale = distance / axis_distance
    return s, distance, (dx * scale, dy * scale, dz * scale)


def has_direction(distance: float) -> bool:
    """Whether a nearest point at signed ``distance`` [m] has a direction toward its obstacle: |d| > ZERO_DISTANCE."""
    return distance > ZERO_DISTANCE or distance < -ZERO_DISTANCE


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


def nearest_on_links(
    pts: list, o, radii: tuple[float, ...] | None = None
) -> list[tuple[float, float, tuple[float, float, float]]]:
    """The nearest point (s, d, o - c) of every whole link (s in [0, 1]) of the end points ``pts`` (a list)
    to ``o``: ``nearest_on_segment`` on the axis, then on the capsule of radius ``radii[i]`` [m] (None: the wire)."""
    return _nearest_on_links(_edges(pts), _offsets(pts, o), radii)


def _nearest_on_links(
    edges: list, offsets: list, radii: tuple[float, ...] | None
) -> list[tuple[float, float, tuple[float, float, float]]]:
    if radii is None:
        return [_nearest(e, r, 0.0, 1.0) for e, r in zip(edges, offsets)]
    return [_on_surface(_nearest(e, r, 0.0, 1.0), radius) for e, r, radius in zip(edges, offsets, radii)]


def closest_points(
    points: np.ndarray, obstacle: np.ndarray, radii: tuple[float, ...] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of each whole link to ``obstacle``: (s (L,), signed surface distance d (L,) [m])."""
    nearest = np.array([n[:2] for n in nearest_on_links(points.tolist(), obstacle.tolist(), radii)])
    return nearest[:, 0], nearest[:, 1]


def approaching_intervals(
    points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Part of each link that moves toward ``obstacle``.

    The approach rate f(s) = (o - p(s)) . v(s) has the sign of the velocity of
    p(s) toward o. On a rigid link (p_{i+1} - p_i) . (v_{i+1} - v_i) = 0, so f is
    linear in s and the approaching part is an interval cut at its root. On a capsule the
    surface point c = p(s) + r u moves toward o at u . (v + omega x r u) = u . v: the same
    intervals, whatever the radius.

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
    """The approaching point of one obstacle: on ``link`` (0-based) at ``s``, at the signed surface
    ``distance`` [m] from the obstacle in the unit ``direction`` u toward it (world, (3,)); the point
    itself is the capsule surface point p(s) + r u (the axis point on a wire link)."""

    link: int
    s: float
    distance: float
    direction: np.ndarray


def approaching_point(points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray,
                      radii: tuple[float, ...] | None = None) -> Approach | None:
    """The approaching point for one obstacle (paper Fig. 1).

    It is the point closest to the obstacle among the parts of the links that move toward
    it, on the capsules of radii ``radii`` [m] (None: the wire). Returns None when no point approaches.
    """
    pts = points.tolist()
    edges, offsets = _edges(pts), _offsets(pts, obstacle.tolist())
    return _approach(edges, offsets, velocities.tolist(), _nearest_on_links(edges, offsets, radii), radii)


def _approach(edges: list, offsets: list, velocities: list, whole: list, radii: tuple[float, ...] | None,
              candidates: list | None = None) -> Approach | None:
    """``approaching_point`` from the links' ``_edges``, the obstacle's ``_offsets`` and the point velocities.

    ``whole`` is ``_nearest_on_links(edges, offsets, radii)``: a link whose two ends both
    approach approaches along all of [0, 1], so its nearest point is the whole link's.
    The nearest surface point of an approaching interval is that of its nearest axis point
    (d = d_axis - r grows with d_axis). ``candidates``, when given, receives each link's
    approaching point as (link, s, d, o - c).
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
            nearest = _nearest(edges[i], offsets[i], *interval)
            s, distance, offset = nearest if radii is None else _on_surface(nearest, radii[i])
        # A point at the obstacle itself has no direction toward it (has_direction, inlined: the per-step loop).
        pointed = distance > ZERO_DISTANCE or distance < -ZERO_DISTANCE
        if pointed and candidates is not None:
            candidates.append((i, s, distance, offset))
        if pointed and distance < best_distance:
            best, best_distance = (i, s, offset), distance
    if best is None:
        return None
    link, s, (dx, dy, dz) = best
    # Float division is numpy's elementwise division, without building an array first.
    return Approach(link, s, best_distance, np.array((dx / best_distance, dy / best_distance, dz / best_distance)))


def approach_candidates(points: np.ndarray, velocities: np.ndarray, obstacle: np.ndarray,
                        radii: tuple[float, ...] | None = None) -> list[Approach]:
    """Each link's approaching point for one obstacle: the nearest point of its approaching part.

    The approaching point of ``approaching_point`` is the nearest of these.
    """
    pts = points.tolist()
    edges, offsets = _edges(pts), _offsets(pts, obstacle.tolist())
    found: list = []
    _approach(edges, offsets, velocities.tolist(), _nearest_on_links(edges, offsets, radii), radii, found)
    return [Approach(i, s, d, np.array(offset) / d) for i, s, d, offset in found]


class WireNearest(NamedTuple):
    """Per obstacle (K lists): ``nearest_on_links`` of each obstacle, its ``approaching_point``, and
    each link's approaching point as (link, s, d [m], o - c [m]) (``approach_candidates``)."""

    links: list[list[tuple[float, float, tuple[float, float, float]]]]
    approaches: list[Approach | None]
    candidates: list[list[tuple[int, float, float, tuple[float, float, float]]]]


def wire_nearest(points: np.ndarray, velocities: np.ndarray, obstacles: np.ndarray, approach: bool = True,
                 radii: tuple[float, ...] | None = None, obstacle_radii: tuple[float, ...] | None = None,
                 obstacle_velocities: np.ndarray | None = None) -> WireNearest:
    """Nearest points of every link to each obstacle (K, 3) [m] and its approaching point, on the
    capsules of radii ``radii`` [m] (None: the wire).

    Contacts and the approaching point need the same per-link nearest points; this
    computes them once for both. ``approach=False`` leaves the approaching points out
    (None, no candidates): ``velocities`` is then not read.

    A sphere obstacle of radius ``obstacle_radii[k]`` [m] (None: points) is its centre against the
    capsules grown by that radius: d is then the gap between the surfaces and o - c = d u stays the
    offset from the robot's surface point c = p + r u to the sphere's surface. A moving obstacle
    (``obstacle_velocities`` (K, 3) [m/s], None: all at rest) approaches with the relative velocities
    v_i - v_o of the wire points.
    """
    pts, vels = points.tolist(), velocities.tolist()
    edges = _edges(pts)
    links, approaches, candidates = [], [], []
    grown = radii
    for k, o in enumerate(np.asarray(obstacles, dtype=float).reshape(-1, 3).tolist()):
        if obstacle_radii is not None:
            r_o = obstacle_radii[k]
            grown = tuple(r + r_o for r in radii) if radii is not None else (r_o,) * len(edges)
        relative = vels
        if obstacle_velocities is not None and approach:
            vx, vy, vz = obstacle_velocities[k].tolist()
            relative = [(x - vx, y - vy, z - vz) for x, y, z in vels]
        offsets = _offsets(pts, o)
        whole = _nearest_on_links(edges, offsets, grown)
        links.append(whole)
        candidates.append([])
        approaches.append(_approach(edges, offsets, relative, whole, grown, candidates[-1]) if approach else None)
    return WireNearest(links, approaches, candidates)


def point_jacobian(jacobians: np.ndarray, link: int, s: float) -> np.ndarray:
    """Jacobian of the axis point p(s) on ``link``: J_i + s (J_{i+1} - J_i), exact on a rigid link (3, nv)."""
    return jacobians[link] + s * (jacobians[link + 1] - jacobians[link])


def surface_jacobians(axis_jacobians: np.ndarray, links: np.ndarray, directions: np.ndarray,
                      radii: tuple[float, ...] | None, angular_jacobians: np.ndarray | None) -> np.ndarray:
    """Jacobians of capsule surface points c = p + r u held fixed in their link's body, (n, 3, nv) [m/rad].

    d c/dt = v_p + omega x (r u), so J_c = J_v - r [u]x J_w, with J_v the axis point's Jacobian
    (``axis_jacobians``, (n, 3, nv)), each point on link ``links[k]`` (0-based, (n,)) with radius
    r = ``radii[link]`` [m] and angular Jacobian J_w = ``angular_jacobians[link]`` of the link's body
    (world axes, (L, 3, nv)), and u the unit direction toward the obstacle (``directions``, (n, 3)).
    ``radii`` None (the wire) returns ``axis_jacobians`` itself; points with r = 0 keep their axis
    Jacobian exactly (no -0.0 from r [u]x J_w).
    """
    if radii is None:
        return axis_jacobians
    r = np.array(radii)[links]
    on = np.flatnonzero(r > 0)
    out = axis_jacobians.copy()
    if len(on):
        u, w = directions[on][:, :, None], angular_jacobians[links[on]]
        # u x w_j for every column w_j of J_w: the rows of [u]x J_w.
        cross = np.stack([u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1],
                          u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2],
                          u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]], axis=1)
        out[on] -= r[on][:, None, None] * cross
    return out
