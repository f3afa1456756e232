"""The human as the constraints see it: spheres with limits of their own, at rest or moving.

A scenario's obstacle k is a point o_k (paper Sec. III-A) where a human stands, at rest or
moving along a path (``scenario.Scenario.paths``). The config's human is either that point
(the paper: one part of radius 0 with the run's limits) or a model of body parts
(``human.model``): spheres, each with its ISO/TS 15066 region's limits, facing the robot's
base (the world origin) and placed by o_k (``placed_offsets``): ``placement: floor`` stands
the human on the floor with the front of its body touching o_k, on the horizontal line from
the base through o_k; ``placement: anchor`` puts the anchor part's centre at o_k. Each
(obstacle, part) pair is one sphere for the engine, in the order k P + p.

A sphere of radius r_o enters the geometry as the Minkowski sum: its gap to a capsule of
radius r is the distance of its centre to the capsule of radius r + r_o, and the rows of
the point human hold with that gap and the centre's velocity. A moving sphere's velocity
v_o enters as the relative velocity: the robot point c approaches at u^T (v_c - v_o).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .body_regions import DESIGN_ESTIMATE
from .config import Config
from .scenario import Scenario


@dataclass(frozen=True)
class Obstacles:
    """The spheres of a scenario at one sample, one entry each.

    Attributes:
        centers: centres in world, (K, 3) [m].
        velocities: their velocities in world, (K, 3) [m/s]; None: all at rest.
        radii: sphere radii, (K,) [m]; None: all points (the paper's human).
        energy_safe: E_safe of each sphere's body region, (K,) [J].
        force_safe: F_safe of each, (K,) [N].
        stiffness: contact spring k_h of each, (K,) [N/m].
        inv_mass: 1/m_H of each in the reduced mass, (K,) [1/kg]; 0 with limits.mass_model: robot.
        ahead: the same spheres at the end of the step, where their paths have them then (None: at rest,
            or not known).
    """

    centers: np.ndarray
    velocities: np.ndarray | None
    radii: tuple[float, ...] | None
    energy_safe: np.ndarray
    force_safe: np.ndarray
    stiffness: np.ndarray
    inv_mass: np.ndarray
    ahead: Obstacles | None = None

    @property
    def count(self) -> int:
        return len(self.centers)

    @property
    def row_velocities(self) -> np.ndarray | None:
        """v_o at the end of the step [m/s], (K, 3): a row bounds the relative speed of sample k+1, and a path
        may change its velocity within the step (a human that stops); None: at rest."""
        return self.velocities if self.ahead is None else self.ahead.velocities

    def after(self, dt: float) -> Obstacles:
        """The spheres ``dt`` [s] later (the pose predicted for the end of a step): ``ahead`` when known,
        else moved at their present velocities."""
        if self.ahead is not None:
            return self.ahead
        if self.velocities is None:
            return self
        return Obstacles(self.centers + dt * self.velocities, self.velocities, self.radii, self.energy_safe,
                         self.force_safe, self.stiffness, self.inv_mass)


@dataclass(frozen=True)
class PartTable:
    """The parts of the config's human, one entry each (P parts; the paper's point human is one).

    ``centers`` are the part centres in the human's frame (x forward, y left, z up) [m]; ``anchor`` is
    the index of the part placed at an obstacle point, None to place by height (``placed_offsets``); the
    limits are as in ``Obstacles``; ``names`` and ``regions`` label them.
    """

    names: tuple[str, ...]
    regions: tuple[str | None, ...]
    centers: np.ndarray
    anchor: int | None
    radii: np.ndarray
    energy_safe: np.ndarray
    force_safe: np.ndarray
    stiffness: np.ndarray
    inv_mass: np.ndarray

    @property
    def count(self) -> int:
        return len(self.names)


def part_table(config: Config) -> PartTable:
    """The parts of ``config.human`` with their resolved limits (``human.model``, or the point human)."""
    human, limits = config.human, config.limits
    reduced = limits.mass_model == "reduced"
    if human.model is None:
        inv_mass = 1.0 / human.mass if reduced else 0.0
        return PartTable(("point",), (limits.body_region,), np.zeros((1, 3)), 0, np.zeros(1),
                         np.array([limits.energy_safe]), np.array([limits.force_safe]), np.array([human.stiffness]),
                         np.array([inv_mass]))
    model = human.model
    parts, names = model.parts, tuple(p.name for p in model.parts)
    column = lambda key: np.array([getattr(p, key) for p in parts], dtype=float)  # noqa: E731
    anchor = names.index(model.anchor) if model.placement == "anchor" else None
    return PartTable(names, tuple(p.region for p in parts), np.array([p.center for p in parts], dtype=float), anchor,
                     column("radius"), column("energy_safe"), column("force_safe"), column("stiffness"),
                     1.0 / column("mass") if reduced else np.zeros(len(parts)))


def design_note(config: Config) -> str | None:
    """What every output of a run with ISO/TS 15066 body-region limits says (None for other runs)."""
    model, contact = config.human.model, config.human.contact
    if model is not None and any(p.region for p in model.parts):
        return (f"{DESIGN_ESTIMATE} (a human of {len(model.parts)} body parts, each with its region's; "
                f"{contact} contact)")
    if config.limits.body_region is None:
        return None
    return f"{DESIGN_ESTIMATE} ({config.limits.body_region}; {contact} contact)"


def part_force_limits(config: Config, n_obstacles: int) -> np.ndarray:
    """F_safe of each of the K P spheres of a scenario with ``n_obstacles`` K, (K P,) [N]."""
    return np.tile(part_table(config).force_safe, n_obstacles)


def facing_base(anchor: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) about world z that turns the human's x axis from ``anchor`` toward the robot's
    base, the world origin, in the horizontal plane; world x when the anchor is above the base."""
    toward = -np.asarray(anchor, dtype=float)[:2]
    norm = float(np.hypot(*toward))
    c, s = (toward / norm) if norm > 1e-9 else (1.0, 0.0)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def path_position(path: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and velocity [m/s] at time ``t`` [s] on a piecewise-linear ``path`` of waypoints
    (t_i, x_i, y_i, z_i), (W, 4), times increasing: at rest before the first and after the last, and
    on a segment's velocity from its start time up to (not including) its end time."""
    times = path[:, 0]
    if t < times[0] or len(path) == 1:
        return path[0, 1:].copy(), np.zeros(3)
    if t >= times[-1]:
        return path[-1, 1:].copy(), np.zeros(3)
    i = int(np.searchsorted(times, t, side="right")) - 1
    velocity = (path[i + 1, 1:] - path[i, 1:]) / (times[i + 1] - times[i])
    return path[i, 1:] + (t - times[i]) * velocity, velocity


def placed_offsets(parts: PartTable, point: np.ndarray) -> np.ndarray:
    """The centres of the human's parts relative to the obstacle ``point`` in world, (P, 3) [m].

    The human faces the base (``facing_base``). With an anchor part, its centre is at the point.
    Without, the human stands on the floor (its frame's origin at z = 0) on the horizontal line from the
    base through the point, as near the base as it can without holding the point inside a part: the front
    of the body touches the point, at the part that the point meets first. Where no part reaches the
    point's height (above the head, below the lowest part), the part nearest it in height is lifted or
    lowered with the whole human until its surface holds the point, from the side away from the base.
    """
    rotation = facing_base(point)
    outward = -rotation[:, 0]  # the human's x axis points toward the base
    rotated = parts.centers @ rotation.T
    if parts.anchor is not None:
        return rotated - rotated[parts.anchor]
    # Human origin at (point_x, point_y, 0) + lam outward: part p holds the point while |a_p - lam outward| < r_p,
    # a_p = (0, 0, z) - R c_p, i.e. between the roots lam = a.h +- sqrt((a.h)^2 - |a|^2 + r^2).
    a = np.array([0.0, 0.0, float(point[2])]) - rotated
    along = a @ outward
    disc = along * along - np.einsum("pi,pi->p", a, a) + parts.radii * parts.radii
    if (disc >= 0).any():
        lam = float(np.max((along + np.sqrt(np.maximum(disc, 0.0)))[disc >= 0]))
        return rotated - np.array([0.0, 0.0, float(point[2])]) + lam * outward
    nearest = int(np.argmin(np.abs(parts.centers[:, 2] - float(point[2]))))
    return rotated - rotated[nearest] + parts.radii[nearest] * outward


@dataclass(frozen=True)
class ObstacleSet:
    """Every sphere of one scenario over time: ``at(t)`` gives them at a sample."""

    parts: PartTable
    anchors: np.ndarray  # the scenario's obstacle points, (K, 3) [m]
    paths: tuple[np.ndarray | None, ...]  # per obstacle its waypoints (W, 4) or None (at rest)
    offsets: np.ndarray  # per obstacle its parts' centres relative to the point in world, (K, P, 3) [m]
    _static: Obstacles | None

    @property
    def moving(self) -> bool:
        return self._static is None

    @property
    def count(self) -> int:
        """Spheres K P: the scenario's K obstacles times the human's P parts."""
        return len(self.anchors) * self.parts.count

    def at(self, t: float, dt: float | None = None) -> Obstacles:
        """The spheres at time ``t`` [s]; with ``dt`` [s], moving ones also know where they are at t + dt
        (``ahead``)."""
        if self._static is not None:
            return self._static
        moved = [path_position(p, t) if p is not None else (a, np.zeros(3)) for a, p in zip(self.anchors, self.paths)]
        now = _spheres(self.parts, np.array([m[0] for m in moved]), self.offsets, np.array([m[1] for m in moved]))
        return now if dt is None else dataclasses.replace(now, ahead=self.at(t + dt))


def _spheres(parts: PartTable, anchors: np.ndarray, offsets: np.ndarray, velocities: np.ndarray | None) -> Obstacles:
    count = len(anchors)
    if parts.count == 1 and not offsets.any():
        centers = anchors  # the point human: the scenario's points themselves, bit for bit
    else:
        centers = (anchors[:, None, :] + offsets).reshape(-1, 3)
    radii = tuple(np.tile(parts.radii, count).tolist()) if parts.radii.any() else None
    if velocities is not None:
        velocities = np.repeat(velocities, parts.count, axis=0)
    return Obstacles(centers, velocities, radii, *(np.tile(getattr(parts, key), count)
                                                   for key in ("energy_safe", "force_safe", "stiffness", "inv_mass")))


def static_obstacles(config: Config, points: np.ndarray) -> Obstacles:
    """The spheres of the config's human placed at the obstacle ``points`` (K, 3) [m], at rest."""
    anchors, parts = np.asarray(points, dtype=float).reshape(-1, 3), part_table(config)
    return _spheres(parts, anchors, _offsets(parts, anchors), None)


def obstacle_set(config: Config, scenario: Scenario) -> ObstacleSet:
    """The spheres of ``scenario`` under ``config.human``: each obstacle point carries the config's human,
    placed by the point (``placed_offsets``) and moved with its path, if it has one."""
    parts, anchors = part_table(config), scenario.obstacles
    offsets, paths = _offsets(parts, anchors), scenario.obstacle_paths()
    if all(p is None for p in paths):
        return ObstacleSet(parts, anchors, paths, offsets, _spheres(parts, anchors, offsets, None))
    return ObstacleSet(parts, anchors, paths, offsets, None)


def _offsets(parts: PartTable, anchors: np.ndarray) -> np.ndarray:
    return np.array([placed_offsets(parts, a) for a in anchors]).reshape(len(anchors), parts.count, 3)
