"""Scenarios: a start configuration, an end-effector goal and obstacle positions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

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


@dataclass
class ScenarioSet:
    """Scenarios and how they were found.

    ``contact_time`` [s], ``contact_link`` (1-based) and ``contact_s`` describe where the
    obstacle was placed on the free-motion trajectory; NaN for explicit scenarios.
    """

    scenarios: list[Scenario]
    seed: int
    tries: int
    contact_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_link: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def accepted(self) -> int:
        """Number of scenarios."""
        return len(self.scenarios)

    def arrays(self) -> dict[str, np.ndarray]:
        """Datasets of the ``scenarios`` group; obstacles padded with NaN rows to a common K."""
        k = max((len(s.obstacles) for s in self.scenarios), default=0)
        obstacles = np.full((len(self.scenarios), k, 3), np.nan)
        for i, s in enumerate(self.scenarios):
            obstacles[i, : len(s.obstacles)] = s.obstacles
        out = {
            "q0": np.array([s.q0 for s in self.scenarios]).reshape(len(self.scenarios), -1),
            "goal": np.array([s.goal for s in self.scenarios]).reshape(-1, 3),
            "obstacles": obstacles,
        }
        if len(self.contact_time):
            out.update(contact_time=self.contact_time, contact_link=self.contact_link, contact_s=self.contact_s)
        return out


# ----------------------------------------------------------------------------- search
# Paper Sec. VII-A / SPEC section 7. Try i draws only from its own stream
# SeedSequence(seed, spawn_key=(i,)), so the accepted scenarios do not depend on
# how many workers evaluate the tries or in which order they finish.


@dataclass(frozen=True)
class TryResult:
    """Outcome of one try of the scenario search."""

    index: int
    scenario: Scenario | None
    contact_time: float = float("nan")
    contact_link: int = 0
    contact_s: float = float("nan")

    @property
    def accepted(self) -> bool:
        """Whether the free motion reached its goal and an obstacle was placed."""
        return self.scenario is not None


def try_generator(seed: int, index: int) -> np.random.Generator:
    """The random stream of try ``index``: child ``index`` of SeedSequence(seed)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def draw_goal(rng: np.random.Generator, sc) -> np.ndarray:
    """Goal with |goal_xy| > goal_min_xy and lo < |goal| < hi, by rejection [m]."""
    while True:
        xy = rng.uniform(-sc.goal_box_xy, sc.goal_box_xy, 2)
        z = rng.uniform(*sc.goal_box_z)
        goal = np.array([xy[0], xy[1], z])
        radius = np.linalg.norm(goal)
        if np.linalg.norm(xy) > sc.goal_min_xy and sc.goal_radius[0] < radius < sc.goal_radius[1]:
            return goal


def draw_start(rng: np.random.Generator, sc, robot, data, goal: np.ndarray) -> np.ndarray:
    """q0 with the end-effector off the base axis and far enough from the goal, by rejection [rad]."""
    from .robot import end_effector_position

    while True:
        q0 = rng.uniform(-sc.joint_range, sc.joint_range, robot.nv)
        ee = end_effector_position(robot, data, q0)
        if np.linalg.norm(ee[:2]) > sc.start_min_xy and np.linalg.norm(goal - ee) >= sc.start_goal_distance:
            return q0


def evaluate_try(config, robot, context, index: int) -> TryResult:
    """One try: draw goal and start, simulate free motion, test success, place the obstacle.

    ``context`` is unused (the signature of ``parallel.map_tasks`` tasks).
    """
    from .robot import wire_points
    from .simulation import simulate

    sc = config.scenarios
    rng = try_generator(sc.seed, index)
    data = robot.create_data()
    goal = draw_goal(rng, sc)
    q0 = draw_start(rng, sc, robot, data, goal)
    free = simulate(config, Scenario(q0, goal), with_constraints=False, robot=robot)
    if not free.goal_reached:
        return TryResult(index, None)
    sample = int(rng.integers(0, free.samples))
    link = int(rng.integers(sc.obstacle_links[0], sc.obstacle_links[1] + 1))
    s = float(rng.random())
    points = wire_points(robot, data, free.q[sample])
    # A point of the wire is at distance 0 < r_phi, so the free motion touches it at `sample`.
    obstacle = points[link - 1] + s * (points[link] - points[link - 1])
    return TryResult(index, Scenario(q0, goal, obstacle[None, :]), sample * config.simulation.dt, link, s)


def explicit_scenarios(config) -> ScenarioSet:
    """The scenarios listed under ``scenarios.explicit``, as given."""
    given = [Scenario(e.q0, e.goal, e.obstacles) for e in config.scenarios.explicit]
    return ScenarioSet(given, config.scenarios.seed, len(given))


def search_scenarios(
    config, workers: int = 1, on_try: Callable[[TryResult, int], None] | None = None
) -> ScenarioSet:
    """Tries 0, 1, 2, ... until ``scenarios.count`` are accepted (SPEC section 7).

    The accepted set is the first ``count`` accepted tries in try order, whatever
    the number of workers. ``on_try(result, accepted_so_far)`` is called per try.

    Raises:
        RuntimeError: ``scenarios.max_tries`` tries did not yield ``count`` scenarios.
    """
    from .parallel import map_tasks

    sc = config.scenarios
    accepted: list[TryResult] = []
    tries = 0
    for result in map_tasks(evaluate_try, config, range(sc.max_tries), workers):
        tries += 1
        if result.accepted:
            accepted.append(result)
        if on_try is not None:
            on_try(result, len(accepted))
        if len(accepted) == sc.count:
            break
    else:
        raise RuntimeError(
            f"only {len(accepted)} of {sc.count} scenarios after scenarios.max_tries = {sc.max_tries} tries"
        )
    return ScenarioSet(
        [r.scenario for r in accepted],
        sc.seed,
        tries,
        np.array([r.contact_time for r in accepted]),
        np.array([r.contact_link for r in accepted], dtype=float),
        np.array([r.contact_s for r in accepted]),
    )
