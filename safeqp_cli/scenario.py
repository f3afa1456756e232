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
        obstacles: obstacle centres in world [m], (K, 3); K may be 0.
    """

    q0: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "q0", np.array(self.q0, dtype=float).ravel())
        object.__setattr__(self, "goal", np.array(self.goal, dtype=float).reshape(3))
        object.__setattr__(self, "obstacles", np.array(self.obstacles, dtype=float).reshape(-1, 3))
