"""Scenario sets and the randomized scenario search (paper Sec. VII-A; docs/method.md, Scenario search)."""

from __future__ import annotations

import contextlib
import itertools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .scenario import Scenario


@dataclass
class ScenarioSet:
    """Scenarios and how they were found.

    ``contact_time`` [s], ``contact_link`` (1-based) and ``contact_s`` describe where the
    obstacles were placed on the free-motion trajectory: (N,) when the search places one
    obstacle per scenario (``scenarios.obstacles`` = 1, the layout of the files made before
    it could be more), (N, K) for K > 1, column j for obstacle j; empty for explicit scenarios.
    ``tries`` counts the tries evaluated, all of 0 .. tries-1; ``complete`` is False
    for the checkpoint of a search still under way or interrupted.
    """

    scenarios: list[Scenario]
    seed: int
    tries: int
    contact_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_link: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    complete: bool = True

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
        # A search checkpoint may hold no scenario yet: q0 is then (0, 0).
        q0 = np.zeros((0, 0))
        if self.scenarios:
            q0 = np.array([s.q0 for s in self.scenarios]).reshape(len(self.scenarios), -1)
        out = {
            "q0": q0,
            "goal": np.array([s.goal for s in self.scenarios]).reshape(-1, 3),
            "obstacles": obstacles,
        }
        if len(self.contact_time):
            out.update(contact_time=self.contact_time, contact_link=self.contact_link, contact_s=self.contact_s)
        if any(s.moving for s in self.scenarios):
            # Only sets with a moving obstacle store paths: a set at rest keeps the datasets (and hash) of before.
            w = max(s.paths.shape[1] for s in self.scenarios)
            paths = np.full((len(self.scenarios), k, w, 4), np.nan)
            for i, s in enumerate(self.scenarios):
                paths[i, : s.paths.shape[0], : s.paths.shape[1]] = s.paths
            out["paths"] = paths
        return out


# ----------------------------------------------------------------------------- search
# Paper Sec. VII-A (docs/method.md, Scenario search). Try i draws only from its own stream
# SeedSequence(seed, spawn_key=(i,)), so the accepted scenarios do not depend on
# how many workers evaluate the tries or in which order they finish.


@dataclass(frozen=True)
class TryResult:
    """Outcome of one try of the scenario search.

    ``contact_time`` [s], ``contact_link`` (1-based) and ``contact_s`` hold one entry per
    obstacle of the scenario, in the order drawn (``draw_placements``); empty when rejected.
    """

    index: int
    scenario: Scenario | None
    contact_time: tuple[float, ...] = ()
    contact_link: tuple[int, ...] = ()
    contact_s: tuple[float, ...] = ()

    @property
    def accepted(self) -> bool:
        """Whether the free motion reached its goal and its obstacles were placed."""
        return self.scenario is not None


def try_generator(seed: int, index: int) -> np.random.Generator:
    """The random stream of try ``index``: child ``index`` of SeedSequence(seed)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


#: Rejection draws of a goal or a start before the config is declared impossible (an acceptable
#: draw of the paper's config takes a few; a config that no draw can satisfy would loop forever).
MAX_DRAWS = 100_000


def draw_goal(rng: np.random.Generator, sc) -> np.ndarray:
    """Goal with |goal_xy| > goal_min_xy and lo < |goal| < hi, by rejection [m].

    Raises:
        RuntimeError: no goal found in ``MAX_DRAWS`` draws (the config's goal region is empty).
    """
    for _ in range(MAX_DRAWS):
        xy = rng.uniform(-sc.goal_box_xy, sc.goal_box_xy, 2)
        z = rng.uniform(*sc.goal_box_z)
        goal = np.array([xy[0], xy[1], z])
        radius = np.linalg.norm(goal)
        if np.linalg.norm(xy) > sc.goal_min_xy and sc.goal_radius[0] < radius < sc.goal_radius[1]:
            return goal
    raise RuntimeError(
        f"no goal in {MAX_DRAWS} draws satisfies scenarios.goal_min_xy and scenarios.goal_radius "
        "within scenarios.goal_box_xy and goal_box_z; the goal region is empty or tiny"
    )


def start_bounds(robot, joint_range: float) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the start draws per joint [rad, or m for a prismatic joint], (nv,) each.

    ``robot.joint_intervals`` about 0: the URDF's position limits cut to +-``joint_range`` (the limits
    alone where they lie entirely beyond it), +-``joint_range`` for a joint without usable limits. The
    paper robot's limits (+-1000) are wider than +-pi, so its draws are the paper's.
    """
    from .robot import joint_intervals

    return joint_intervals(robot.model, joint_range)


def draw_start(rng: np.random.Generator, sc, robot, data, goal: np.ndarray) -> np.ndarray:
    """q0 within ``start_bounds``, the end-effector off the base axis and far enough from the goal, by rejection.

    Raises:
        RuntimeError: no start found in ``MAX_DRAWS`` draws.
    """
    from .robot import end_effector_position

    lower, upper = start_bounds(robot, sc.joint_range)
    for _ in range(MAX_DRAWS):
        q0 = rng.uniform(lower, upper, robot.nv)
        ee = end_effector_position(robot, data, q0)
        if np.linalg.norm(ee[:2]) > sc.start_min_xy and np.linalg.norm(goal - ee) >= sc.start_goal_distance:
            return q0
    raise RuntimeError(
        f"no start in {MAX_DRAWS} draws satisfies scenarios.start_min_xy and scenarios.start_goal_distance "
        f"for the goal {np.round(goal, 3).tolist()} m; the robot cannot reach such starts"
    )


def draw_try(config, robot, data, index: int) -> tuple[np.random.Generator, Scenario]:
    """Goal and start of try ``index`` (its free-motion scenario) and its stream, positioned after them."""
    rng = try_generator(config.scenarios.seed, index)
    goal = draw_goal(rng, config.scenarios)
    return rng, Scenario(draw_start(rng, config.scenarios, robot, data, goal), goal)


def draw_placements(rng: np.random.Generator, sc, samples: int) -> list[tuple[int, int, float]]:
    """(sample, link, s) of each of the ``sc.obstacles`` obstacles of a scenario, drawn in turn from ``rng``.

    Obstacle 0: its sample uniform in 0 .. ``samples`` - 1, its link uniform in ``sc.obstacle_links``
    (1-based), s uniform in [0, 1). Obstacle j >= 1, drawn after obstacle j - 1: its sample uniform among
    the samples not used by obstacles 0 .. j-1 (the i-th of them in increasing order, i uniform in
    0 .. ``samples`` - j - 1), its link uniform among the links of ``sc.obstacle_links`` not used by them
    (among all of the range once every link is used), s uniform in [0, 1). Obstacle 0 takes the draws
    of the one-obstacle search: ``rng.integers(0, n)`` is ``rng.integers(lo, lo + n) - lo``, draw for draw.
    Needs ``sc.obstacles`` <= ``samples`` (the config's validator ensures it for every try).
    """
    lo, hi = sc.obstacle_links
    every_link = list(range(lo, hi + 1))
    placements: list[tuple[int, int, float]] = []
    for _ in range(sc.obstacles):
        free_samples = np.setdiff1d(np.arange(samples), [p[0] for p in placements])
        sample = int(free_samples[rng.integers(0, len(free_samples))])
        links = [link for link in every_link if link not in {p[1] for p in placements}] or every_link
        link = links[int(rng.integers(0, len(links)))]
        placements.append((sample, link, float(rng.random())))
    return placements


def surface_direction(rng: np.random.Generator, edge: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to ``edge``, uniform in angle about it, drawn from ``rng`` (one draw).

    A capsule link's obstacle sits at its axis point plus radius times this vector: on the surface, where
    the free motion touches it. A wire link (radius 0) draws nothing, so its searches are those of before.
    """
    axis = edge / np.linalg.norm(edge)
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]  # the world axis least aligned with the link
    first = np.cross(axis, helper)
    first /= np.linalg.norm(first)
    angle = 2.0 * np.pi * rng.random()
    return np.cos(angle) * first + np.sin(angle) * np.cross(axis, first)


def evaluate_try(config, robot, context, index: int) -> TryResult:
    """One try: draw goal and start, simulate free motion, test success, place the obstacles.

    ``context`` is unused (the signature of ``parallel.map_tasks`` tasks).
    """
    return evaluate_tries(config, robot, context, range(index, index + 1))[0]


def evaluate_tries(config, robot, context, indices: range) -> list[TryResult]:
    """``evaluate_try`` of each index, with the free motions stepped in lockstep.

    ``simulation.simulate_many`` gives each try the trajectory it gets alone, so the
    results are those of the tries one by one.
    """
    from .robot import wire_points
    from .simulation import simulate_many

    sc = config.scenarios
    data = robot.create_data()
    rngs, drawn = zip(*(draw_try(config, robot, data, i) for i in indices)) if len(indices) else ((), ())
    results = []
    for index, rng, free_scenario, free in zip(
        indices, rngs, drawn, simulate_many(config, list(drawn), with_constraints=False, robot=robot)
    ):
        if not free.goal_reached:
            results.append(TryResult(index, None))
            continue
        placements = draw_placements(rng, sc, free.samples)
        obstacles = []
        for sample, link, s in placements:
            points = wire_points(robot, data, free.q[sample])
            # A point of the link's surface is at distance 0 < r_phi, so the free motion touches it at `sample`.
            axis = points[link - 1] + s * (points[link] - points[link - 1])
            obstacles.append(axis + robot.radii[link - 1] * surface_direction(rng, points[link] - points[link - 1])
                             if robot.radii[link - 1] > 0 else axis)
        samples, links, positions = zip(*placements)
        times = tuple(sample * config.simulation.dt for sample in samples)
        paths = None
        if sc.human_speed > 0:
            paths = np.array([walking_path(o, t, sc, config.simulation.duration) for o, t in zip(obstacles, times)])
        scenario = Scenario(free_scenario.q0, free_scenario.goal, np.array(obstacles), paths)
        if (sc.start_free or config.human.model is not None) and starts_in_contact(config, robot, data, scenario):
            results.append(TryResult(index, None))  # a human standing where the robot starts: no approach to test
            continue
        results.append(TryResult(index, scenario, times, links, positions))
    return results


def starts_in_contact(config, robot, data, scenario: Scenario) -> bool:
    """Whether the config's human, placed by the scenario's obstacles (``obstacles.obstacle_set``), is within
    the contact radius r_phi of the robot's links at the start, q0 at t = 0."""
    from .geometry import wire_nearest
    from .human import any_contact
    from .obstacles import obstacle_set
    from .robot import wire_points

    spheres = obstacle_set(config, scenario).at(0.0)
    points = wire_points(robot, data, scenario.q0)
    nearest = wire_nearest(points, np.zeros_like(points), spheres.centers, approach=False,
                           radii=robot.radii if robot.capsules else None,
                           obstacle_radii=spheres.radii)
    return any_contact(nearest.links, config.human.radius)


def walking_path(point: np.ndarray, time: float, sc, duration: float) -> np.ndarray:
    """Waypoints (t [s], x, y, z [m]), (2, 4), of a human walking horizontally at ``sc.human_speed`` [m/s] so
    that it is at ``point`` at ``time``, the moment the free motion passes there.

    ``sc.human_direction``: toward_base walks toward the robot's base (the world origin), away_from_base
    from it (world x where the point is above the base). ``sc.human_walk``: stop arrives at the point at
    ``time`` and stands there (walking from t = 0); through walks on at the same velocity until ``duration``.
    """
    toward = -np.asarray(point, dtype=float)[:2]
    norm = float(np.hypot(*toward))
    heading = np.array([*(toward / norm if norm > 1e-9 else (-1.0, 0.0)), 0.0])
    velocity = sc.human_speed * (heading if sc.human_direction == "toward_base" else -heading)
    start = np.array([0.0, *(point - time * velocity)])
    if sc.human_walk == "through":
        return np.vstack([start, [duration, *(point + (duration - time) * velocity)]])
    if time > 0:
        return np.vstack([start, [time, *point]])
    return np.array([[0.0, *point], [duration, *point]])  # placed at t = 0: it stands there from the start


def placement_arrays(accepted: list[TryResult], obstacles: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``ScenarioSet``'s contact_time [s], contact_link and contact_s of ``accepted`` tries of
    ``obstacles`` obstacles each: (N,) for one obstacle, (N, K) for K > 1."""
    shape = (len(accepted),) if obstacles == 1 else (len(accepted), obstacles)
    return tuple(
        np.array([getattr(r, name) for r in accepted], dtype=float).reshape(shape)
        for name in ("contact_time", "contact_link", "contact_s")
    )


def accepted_tries(sset: ScenarioSet) -> list[TryResult]:
    """The accepted tries of a search checkpoint, in order (their indices are not stored: -1).

    Raises:
        ValueError: the contact arrays do not hold one row per scenario.
    """
    n, arrays = len(sset.scenarios), (sset.contact_time, sset.contact_link, sset.contact_s)
    if any(len(a) != n for a in arrays):
        raise ValueError(f"a search checkpoint of {n} scenarios needs a contact_time, contact_link and "
                         "contact_s row per scenario")
    if n == 0:
        return []
    rows = [np.asarray(a, dtype=float).reshape(n, -1) for a in arrays]
    return [
        TryResult(-1, scenario, tuple(map(float, t)), tuple(map(int, link)), tuple(map(float, s)))
        for scenario, t, link, s in zip(sset.scenarios, *rows)
    ]


def explicit_scenarios(config) -> ScenarioSet:
    """The scenarios listed under ``scenarios.explicit``, as given (a constant velocity as the path from the
    obstacle's centre at t = 0 to where it is at the end of the simulation)."""
    duration = config.simulation.duration
    given = []
    for e in config.scenarios.explicit:
        obstacles = np.array(e.obstacles, dtype=float).reshape(-1, 3)
        paths = None
        if e.velocities is not None:
            paths = np.array([[[0.0, *o], [duration, *(o + duration * np.array(v))]]
                              for o, v in zip(obstacles, e.velocities)]).reshape(-1, 2, 4)
        elif e.paths is not None:
            paths = np.full((len(obstacles), max(map(len, e.paths), default=0), 4), np.nan)
            for i, path in enumerate(e.paths):
                paths[i, : len(path)] = np.array(path, dtype=float).reshape(-1, 4)
        given.append(Scenario(e.q0, e.goal, obstacles, paths))
    return ScenarioSet(given, config.scenarios.seed, len(given))


def check_scenarios(scenarios: list[Scenario], robot, source: str, key: str = "scenarios") -> None:
    """Raise ``ConfigError`` naming ``source`` and ``key.i.q0`` if a start does not fit the robot, or
    ``key.i.NAME`` if a start, goal or obstacle is not finite."""
    from .config import ConfigError

    for i, scenario in enumerate(scenarios):
        if len(scenario.q0) != robot.nv:
            raise ConfigError(f"{source}: {key}.{i}.q0 has {len(scenario.q0)} values, the robot has {robot.nv} joints")
        for name in ("q0", "goal", "obstacles"):
            if not np.all(np.isfinite(getattr(scenario, name))):
                raise ConfigError(f"{source}: {key}.{i}.{name} holds a value that is not a finite number")


#: Tries per task: their free motions are stepped in lockstep, which shares the per-step
#: arithmetic. The accepted set does not depend on it; a search computes up to a few tasks
#: per worker beyond its last accepted try (those in flight are ended unused).
TRIES_PER_TASK = 32

#: A search under way is checkpointed after every accepted try and at least every this many tries.
CHECKPOINT_TRIES = 64


def search_scenarios(
    config,
    workers=1,
    on_try: Callable[[TryResult, int], None] | None = None,
    resume_from: ScenarioSet | None = None,
    on_checkpoint: Callable[[ScenarioSet], None] | None = None,
    urdf: str | None = None,
) -> ScenarioSet:
    """Tries 0, 1, 2, ... until ``scenarios.count`` are accepted (docs/method.md, Scenario search).

    ``workers`` is a count of local processes or a ``parallel.Executor``. The accepted
    set is the first ``count`` accepted tries in try order, whatever the executor.
    ``on_try(result, accepted_so_far)`` is called per try.
    ``on_checkpoint(partial)`` receives the search so far (``complete=False``) after
    every accepted try, every ``CHECKPOINT_TRIES`` tries and on an interruption;
    ``resume_from`` such a checkpoint continues at its next try and ends with the
    same set as an uninterrupted search. ``urdf``: the URDF text the workers build the robot from
    (``parallel.map_tasks``); None reads ``robot.urdf``.

    Raises:
        ConfigError: the success test needs more samples than a try simulates, or
            ``resume_from`` has another number of obstacles per scenario than ``scenarios.obstacles``.
        RuntimeError: ``scenarios.max_tries`` tries did not yield ``count`` scenarios.
    """
    from .config import ConfigError
    from .parallel import map_tasks

    sc = config.scenarios
    if sc.success_samples > config.simulation.samples:
        # No try could ever pass: refuse instead of spinning through max_tries.
        raise ConfigError(
            f"scenarios.success_samples = {sc.success_samples} needs more samples than "
            f"simulation.duration / dt gives ({config.simulation.samples})"
        )
    accepted: list[TryResult] = []
    tries = 0
    if resume_from is not None:
        tries = resume_from.tries
        accepted = accepted_tries(resume_from)
        held = {len(r.contact_time) for r in accepted}
        if held - {sc.obstacles}:
            raise ConfigError(f"the search to resume places {', '.join(map(str, sorted(held)))} obstacles per "
                              f"scenario, scenarios.obstacles = {sc.obstacles}")

    def snapshot(complete: bool) -> ScenarioSet:
        return ScenarioSet([r.scenario for r in accepted], sc.seed, tries,
                           *placement_arrays(accepted, sc.obstacles), complete)

    if len(accepted) >= sc.count:
        return snapshot(True)
    blocks = (range(i, min(i + TRIES_PER_TASK, sc.max_tries)) for i in range(tries, sc.max_tries, TRIES_PER_TASK))
    # closing(): the workers are ended in this frame also when the search returns early; left to
    # garbage collection, that teardown would run as a finalizer, where an interrupt is dropped.
    try:
        with contextlib.closing(map_tasks(evaluate_tries, config, blocks, workers, urdf=urdf)) as results:
            for result in itertools.chain.from_iterable(results):
                tries += 1
                if result.accepted:
                    accepted.append(result)
                if on_try is not None:
                    on_try(result, len(accepted))
                if len(accepted) == sc.count:
                    return snapshot(True)
                if on_checkpoint is not None and (result.accepted or tries % CHECKPOINT_TRIES == 0):
                    on_checkpoint(snapshot(False))
    except KeyboardInterrupt:
        if on_checkpoint is not None:
            on_checkpoint(snapshot(False))
        raise
    raise RuntimeError(
        f"only {len(accepted)} of {sc.count} scenarios after scenarios.max_tries = {sc.max_tries} tries"
    )
