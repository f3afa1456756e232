"""A scenario, the input of one simulation: start configuration, end-effector goal, obstacles.

Its own module so that the simulation and the scenario search both import it without
importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Scenario:
    """One reaching task near human obstacles.

    Attributes:
        q0: initial joint positions [rad], (n,); the robot starts at rest.
        goal: end-effector goal in world [m], (3,).
        obstacles: obstacle centres in world [m], (K, 3); K may be 0. A moving obstacle's point is
            where its human is placed (and oriented from): on the free motion's path at its time.
        paths: each obstacle's waypoints (t [s], x, y, z [m]) in world, (K, W, 4), times increasing,
            rows of NaN padding a shorter path; W = 0 (the default), or a path of NaN only: at rest at
            its point. Between waypoints the obstacle moves at constant velocity, before the first and
            after the last it stands (``obstacles.path_position``).
    """

    q0: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    paths: np.ndarray | None = None

    def __post_init__(self) -> None:
        q0, goal = np.array(self.q0, dtype=float).ravel(), np.array(self.goal, dtype=float)
        obstacles = np.array(self.obstacles, dtype=float)
        if goal.size != 3:
            raise ValueError(f"goal: expected a point x, y, z [m], got {goal.size} value(s)")
        if not (obstacles.shape[-1:] == (3,) and obstacles.ndim <= 2) and obstacles.size:
            raise ValueError(f"obstacles: expected (K, 3) points x, y, z [m], got shape {obstacles.shape}")
        for name, values in (("q0", q0), ("goal", goal), ("obstacles", obstacles)):
            if not np.isfinite(values).all():
                raise ValueError(f"{name}: holds a value that is not a finite number ({values.tolist()})")
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "goal", goal.reshape(3))
        object.__setattr__(self, "obstacles", obstacles.reshape(-1, 3))
        k = len(self.obstacles)
        paths = np.zeros((k, 0, 4)) if self.paths is None else np.array(self.paths, dtype=float)
        if paths.ndim != 3 or paths.shape[0] != k or paths.shape[2] != 4:
            raise ValueError(f"paths: expected (K, W, 4) waypoints (t, x, y, z) for the {k} obstacles, got shape "
                             f"{paths.shape}")
        for i, path in enumerate(self._waypoints(paths)):
            if path is not None and not np.all(np.diff(path[:, 0]) > 0):
                raise ValueError(f"paths: the waypoint times of obstacle {i} must increase")
        object.__setattr__(self, "paths", paths)

    @staticmethod
    def _waypoints(paths: np.ndarray) -> list[np.ndarray | None]:
        rows = [p[~np.isnan(p).any(axis=1)] for p in paths]
        return [p if len(p) else None for p in rows]

    @property
    def moving(self) -> bool:
        """Whether any obstacle has a path."""
        return any(p is not None for p in self._waypoints(self.paths))

    def walk_end(self) -> float | None:
        """Time [s] of the last waypoint of the paths that still move up to it, after which those obstacles
        stand (None: no path ends moving, e.g. all at rest or standing from their last waypoint on)."""
        ends = [float(p[-1, 0]) for p in self._waypoints(self.paths)
                if p is not None and len(p) > 1 and np.any(p[-1, 1:] != p[-2, 1:])]
        return max(ends) if ends else None

    def obstacle_paths(self) -> tuple[np.ndarray | None, ...]:
        """Each obstacle's waypoints (W, 4) without padding, or None for an obstacle at rest."""
        return tuple(self._waypoints(self.paths))
