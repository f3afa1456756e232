"""Run configuration: every physical and numerical parameter of a study.

``Config()`` is the paper's setup (Sec. V-VII). ``load_config(path)`` reads a YAML
file whose keys override those defaults. Models are frozen and reject unknown
keys, NaN and infinities, so a typo in a config file is an error, not a silent
default. SI units throughout; angles in rad.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, Union

import yaml
from pydantic import Field, ValidationInfo, field_validator, model_validator

from .config_base import ConfigError, _Section, not_utf8, read_text_file
from .config_constraints import (
    ConstraintsConfig,
    ContactForceConfig,
    ImpactEnergyConfig,
    JointVelocityConfig,
    SafetyConstraintConfig,
    SpeedBarrierConfig,
)
from .config_human import BodyPartConfig, HumanConfig, HumanModelConfig, LimitsConfig, read_model, resolve_human
from .config_robot import (
    DEFAULT_POINTS,
    DEFAULT_URDF,
    ControllerConfig,
    Friction,
    OrientationTaskConfig,
    PostureTaskConfig,
    RobotConfig,
    TaskConfig,
)
from .packages import is_package_url
from .yaml_text import load_yaml, yaml_problem

#: Models defined in the sections' own modules, part of this module's interface.
__all__ = ["DEFAULT_POINTS", "DEFAULT_URDF", "OMITTED_AT_DEFAULT", "BodyPartConfig", "Config", "ConfigError",
           "ConstraintsConfig", "ContactForceConfig", "ControllerConfig", "ExplicitScenario", "Friction",
           "HumanConfig", "HumanModelConfig", "ImpactEnergyConfig", "JointVelocityConfig", "LimitsConfig",
           "OrientationTaskConfig", "PostureTaskConfig", "RobotConfig", "SafetyConstraintConfig", "ScenariosConfig",
           "SUCCESS_KEYS", "SimulationConfig", "SolverConfig", "SpeedBarrierConfig", "TaskConfig", "config_from_text",
           "load_config", "with_overrides", "with_scenarios_of"]

#: |T / dt - round(T / dt)| above which a time T [s] is not a whole number of time steps dt.
STEP_TOL = 1e-6


#: Steps of one simulation at most: a trace holds every sample (some 100 values each), so 1e7 steps are
#: about 8 GB per scenario, far beyond any study here (the paper's runs have 2500).
MAX_STEPS = 10_000_000


class SimulationConfig(_Section):
    """Explicit time stepping (paper eq. 19-21)."""

    dt: float = Field(0.002, gt=0, description="time step [s]")
    duration: float = Field(5.0, gt=0, description="simulated time [s]")
    max_joint_velocity: float = Field(
        1000.0, gt=0, description="a joint faster than this ends the scenario as diverged [rad/s]"
    )

    @field_validator("duration")
    @classmethod
    def _duration_covers_a_step(cls, duration: float, info: ValidationInfo) -> float:
        # A field validator (dt is declared first, so it is in info.data when valid): the
        # error then names simulation.duration, not just the section.
        dt = info.data.get("dt")
        if dt is not None and duration < dt:
            raise ValueError(f"duration must be at least one time step dt = {dt}")
        if dt is not None and abs(duration / dt - round(duration / dt)) > STEP_TOL:
            raise ValueError(f"duration must be a whole number of time steps dt = {dt}")
        if dt is not None and duration / dt > MAX_STEPS:
            raise ValueError(f"duration / dt = {duration / dt:.3g} steps; at most {MAX_STEPS:.0e} (every sample of a "
                             "trace is stored)")
        return duration

    @property
    def samples(self) -> int:
        """Number of samples t = k dt, k = 0 .. duration/dt."""
        return int(round(self.duration / self.dt)) + 1


class SolverConfig(_Section):
    """QP solver."""

    name: Literal["clarabel", "daqp"] = Field("clarabel", description="QP solver")
    max_iter: int = Field(200, ge=1, le=2**31 - 1, description="iteration cap of the solver")
    tolerance: float = Field(1e-8, gt=0, description="feasibility and gap tolerance of the solver")


class ExplicitScenario(_Section):
    """A scenario given by hand, stored as is (no success filter)."""

    q0: tuple[float, ...] = Field(description="initial joint positions [rad]")
    goal: tuple[float, float, float] = Field(description="end-effector goal in world [m]")
    obstacles: tuple[tuple[float, float, float], ...] = Field((), description="obstacle centres in world [m]")
    velocities: Union[tuple[tuple[float, float, float], ...], None] = Field(
        None, description="a constant velocity per obstacle, from its centre at t = 0 [m/s]; null: at rest")
    paths: Union[tuple[tuple[tuple[float, float, float, float], ...], ...], None] = Field(
        None, description="per obstacle its waypoints (t [s], x, y, z [m]), times increasing, piecewise linear, at "
        "rest before the first and after the last ([] for one at rest); the obstacle's centre places and orients a "
        "human model; null: at rest")

    @model_validator(mode="after")
    def _one_motion_per_obstacle(self) -> ExplicitScenario:
        for key in ("velocities", "paths"):
            given = getattr(self, key)
            if given is not None and len(given) != len(self.obstacles):
                raise ValueError(f"{key}: {len(given)} given for {len(self.obstacles)} obstacles (one each)")
        if self.velocities is not None and self.paths is not None:
            raise ValueError("give velocities or paths, not both")
        for i, path in enumerate(self.paths or ()):
            if any(b[0] <= a[0] for a, b in zip(path, path[1:])):
                raise ValueError(f"paths.{i}: waypoint times must increase")
        return self


class ScenariosConfig(_Section):
    """Randomized scenario search (paper Sec. VII-A; docs/method.md, Scenario search)."""

    count: int = Field(50, ge=1, description="scenarios to find")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="root seed; try i draws from SeedSequence(seed).spawn child i "
                      "(stored as a 64-bit attribute)")
    max_tries: int = Field(1_000_000, ge=1, description="give up after this many tries")
    goal_box_xy: float = Field(2.5, gt=0, description="goal x, y uniform in [-a, a] [m]")
    goal_box_z: tuple[float, float] = Field((0.0, 2.5), description="goal z uniform in [lo, hi] [m]")
    goal_min_xy: float = Field(1.0, ge=0, description="keep goals with |goal_xy| above this [m]")
    goal_radius: tuple[float, float] = Field((1.5, 2.5), description="keep goals with lo < |goal| < hi [m]")
    start_min_xy: float = Field(1.0, ge=0, description="keep starts whose end-effector has |p_xy| above this [m]")
    start_goal_distance: float = Field(2.0, ge=0, description="minimum start-to-goal distance [m]")
    joint_range: float = Field(
        math.pi, gt=0, description="q0 uniform in [-a, a] per joint, within the URDF's position limits [rad]")
    success_tolerance: float = Field(0.01, gt=0, description="final distance to goal [m]")
    success_velocity: float = Field(0.01, description="final velocity toward goal at most [m/s]")
    success_samples: int = Field(10, ge=1, description="the success test holds at this many last samples")
    obstacle_links: tuple[int, int] = Field((2, 6), description="obstacle link drawn uniformly in [lo, hi] (1-based)")
    obstacles: int = Field(
        1,
        ge=1,
        description="obstacles K per generated scenario, each a point of the free motion's wire (of a capsule link's "
        "surface, in a direction uniform about its axis drawn after the placements), drawn in turn from "
        "the try's stream: the first at a sample uniform among the simulated ones, a link uniform in obstacle_links "
        "and s uniform in [0, 1); each further one at a sample uniform among those not used by the earlier ones, a "
        "link uniform among the links of obstacle_links not used by them (any of the range once all are used) and s "
        "uniform in [0, 1); at most the samples of a try, simulation.duration / dt + 1",
    )
    start_free: bool = Field(
        False, description="reject a try whose start touches an obstacle: a link within the contact radius "
        "human.radius of it at q0, t = 0 (the paper's search keeps such tries; a search with a human.model always "
        "rejects them)")
    explicit: tuple[ExplicitScenario, ...] = Field((), description="scenarios given by hand; replaces the search (a "
                                                   "search with a human.model also rejects tries whose start "
                                                   "touches it)")
    human_speed: float = Field(
        0.0, ge=0, description="speed of a walking human [m/s] (ISO 13855: 1.6): each obstacle walks horizontally and "
        "is at its placed point when the free motion passes there; 0: at rest"
    )
    human_direction: Literal["toward_base", "away_from_base"] = Field(
        "toward_base", description="where the human walks: toward the robot's base (the world origin) or away from it"
    )
    human_walk: Literal["stop", "through"] = Field(
        "stop", description="stop: walks from t = 0 and stands at the placed point from its time on; through: walks on "
        "at the same velocity to the end of the simulation"
    )

    @field_validator("goal_radius")
    @classmethod
    def _radius_band(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0 <= v[0] < v[1]:
            raise ValueError("needs 0 <= lo < hi (no goal lies in an empty band)")
        return v

    @field_validator("goal_box_z")
    @classmethod
    def _height_range(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] <= v[1]:
            raise ValueError("needs lo <= hi")
        return v

    @field_validator("obstacle_links")
    @classmethod
    def _link_range(cls, v: tuple[int, int]) -> tuple[int, int]:
        if not 1 <= v[0] <= v[1]:
            raise ValueError("needs 1 <= lo <= hi (links are numbered from 1)")
        return v


class Config(_Section):
    """A whole study. ``Config()`` is the paper's setup."""

    robot: RobotConfig = RobotConfig()
    controller: ControllerConfig = ControllerConfig()
    human: HumanConfig = HumanConfig()
    limits: LimitsConfig = LimitsConfig()
    constraints: ConstraintsConfig = ConstraintsConfig()
    simulation: SimulationConfig = SimulationConfig()
    solver: SolverConfig = SolverConfig()
    scenarios: ScenariosConfig = ScenariosConfig()

    @model_validator(mode="before")
    @classmethod
    def _resolve_human(cls, raw: object) -> object:
        # Before validation, where the keys given are known: a region fills only the keys not given beside it,
        # then each part of a human model gets its region's limits, or the run's (now resolved) ones.
        return resolve_human(raw)

    @model_validator(mode="after")
    def _reduced_mass_needs_a_human_mass(self) -> Config:
        if self.limits.mass_model != "reduced":
            return self
        if self.human.model is None and self.human.mass is None:
            raise ValueError("limits.mass_model: reduced needs human.mass [kg] (or a limits.body_region, "
                             "which sets it)")
        massless = [p.name for p in (self.human.model.parts if self.human.model else ()) if p.mass is None]
        if massless:
            raise ValueError(f"limits.mass_model: reduced needs a mass for every part of human.model (a region, "
                             f"human.mass or the part's mass); none for {', '.join(massless)}")
        return self

    @field_validator("scenarios")
    @classmethod
    def _an_obstacle_per_sample(cls, scenarios: ScenariosConfig, info: ValidationInfo) -> ScenariosConfig:
        # Here, not in ScenariosConfig, which cannot see the simulation section (declared before this
        # one, so in info.data when valid); the message names the key.
        simulation = info.data.get("simulation")
        if simulation is not None and scenarios.obstacles > simulation.samples:
            raise ValueError(
                f"scenarios.obstacles = {scenarios.obstacles} exceeds the {simulation.samples} samples of a try "
                "(simulation.duration / dt + 1): each obstacle of a scenario is placed at a sample of its own"
            )
        return scenarios

    def to_yaml(self) -> str:
        """The resolved configuration as YAML text (stored in every result file).

        Every key, but those of ``OMITTED_AT_DEFAULT`` while they hold their default.
        """
        raw = self.model_dump(mode="json")
        for section, key in OMITTED_AT_DEFAULT:
            part = getattr(self, section)
            if getattr(part, key) == type(part).model_fields[key].default:
                del raw[section][key]
        for entry in raw["scenarios"]["explicit"]:  # an explicit obstacle at rest: written as before motion existed
            for key in ("velocities", "paths"):
                if entry[key] is None:
                    del entry[key]
        return yaml.safe_dump(raw, sort_keys=False)


#: (section, key) of the keys added after result files were first written whose default does what
#: the files made before them did (one obstacle; no task but the paper's end point): left out of
#: ``Config.to_yaml`` while at that default, so that a study that does not use the key writes the same
#: config text, and so the same content hashes, as before it.
OMITTED_AT_DEFAULT = (("scenarios", "obstacles"), ("robot", "locked_joints"), ("controller", "tasks"),
                      ("robot", "radii"), ("human", "contact"), ("human", "mass"), ("limits", "body_region"),
                      ("limits", "mass_model"), ("human", "model"), ("scenarios", "human_speed"),
                      ("scenarios", "human_direction"), ("scenarios", "human_walk"),
                      ("constraints", "correction_metric"))


def _resolve_paths(raw: dict, base: Path) -> dict:
    robot = raw.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("urdf"), str) and not is_package_url(robot["urdf"]):
        urdf = Path(robot["urdf"])
        if not urdf.is_absolute():
            robot = {**robot, "urdf": str((base / urdf).resolve())}
            raw = {**raw, "robot": robot}
    return raw


def _merged(below: dict, above: dict) -> dict:
    """``above`` over ``below``: mappings merge key by key, any other value (a list too) replaces."""
    out = dict(below)
    for key, value in above.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _raw_config(text: str, source: str, base: Path | None, seen: tuple[Path, ...] = (),
                origins: dict[tuple, tuple[str, bool]] | None = None) -> dict:
    """The YAML mapping of ``text``, its paths resolved against ``base`` and its ``extends`` files merged below it.

    ``extends: FILE`` (or a list of files, merged in order) names configs, relative to ``base``, whose keys
    this one overrides: ``extends: [ur5.yaml, safest.yaml]`` is the UR5 with the constraints of safest.yaml.
    ``origins``, if given, receives the file each key's value comes from, by key path (section, key, ...).
    """
    try:
        raw = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {yaml_problem(exc)}") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: expected a mapping of sections at the top level, got {type(raw).__name__}")
    if base is not None:
        raw = _resolve_paths(raw, base)
    raw, model_file = read_model(raw, base, source)
    parents = raw.pop("extends", [])
    parents = [parents] if isinstance(parents, str) else parents
    if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
        raise ConfigError(f"{source}: extends: expected a file name or a list of file names, got {parents!r}")
    below: dict = {}
    for name in parents:
        path = ((base or Path.cwd()) / name).resolve()
        if path in seen:
            raise ConfigError(f"{source}: extends: {name} extends itself (through {' -> '.join(map(str, seen))})")
        parent_text = read_text_file(path, f"{source}: extends: ")
        below = _merged(below, _raw_config(parent_text, str(path), path.parent, (*seen, path), origins))
    if origins is not None:
        _record_origins(raw, source, (), origins)
        if model_file is not None:  # the parts of a human model come from its own file
            model = raw["human"]["model"]
            origins[("human", "model")] = (str(model_file), isinstance(model, dict))
            _record_origins(model, str(model_file), ("human", "model"), origins)
    return _merged(below, raw)


def _record_origins(node: object, source: str, prefix: tuple, origins: dict[tuple, tuple[str, bool]]) -> None:
    """Note ``source`` as the file of every key and list item below ``prefix`` of ``node`` (a file's own YAML),
    with whether the value there is a mapping (which several files may share)."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        origins[(*prefix, key)] = (source, isinstance(value, dict))
        _record_origins(value, source, (*prefix, key), origins)


def _origin(loc: tuple, error_type: str, origins: dict[tuple, tuple[str, bool]]) -> str | None:
    """The file that set the value a validation error at ``loc`` is about, or None when no one file did: a value
    a validator derived (a body region's limits copied into its parts), or a mapping several files merge.

    Elements of ``loc`` that are no key of the YAML (the tags of a discriminated union) are passed over; a
    missing key is the file's that wrote the list item lacking it."""
    path, last_matched = (), False
    for i, part in enumerate(loc):
        if (*path, part) in origins:
            path, last_matched = (*path, part), i == len(loc) - 1
    if not path:
        return None
    source, mapping = origins[path]
    if error_type == "missing":
        return source if isinstance(path[-1], int) else None
    return source if last_matched and not mapping else None


#: Characters of an offending value that an error message repeats at most.
ECHO_CHARS = 200


def _echo(value: object) -> str:
    """``repr(value)`` cut after ECHO_CHARS characters."""
    text = repr(value)
    return text if len(text) <= ECHO_CHARS else text[:ECHO_CHARS] + f"... ({len(text)} characters)"


def config_from_text(text: str, source: str = "<string>", base: Path | None = None) -> Config:
    """Parse YAML ``text`` into a Config; ``base`` resolves relative paths and ``extends`` files."""
    from pydantic import ValidationError

    origins: dict[tuple, tuple[str, bool]] = {}
    raw = _raw_config(text, source, base, () if base is None or source == "<string>" else (Path(source).resolve(),),
                      origins)
    try:
        return Config.model_validate(raw)
    except ValidationError as exc:
        lines = []
        for loc, error_type, message, value in _readable_errors(exc.errors()):
            key = ".".join(str(p) for p in loc) or "(top level)"
            origin = _origin(loc, error_type, origins)
            where = "" if origin in (None, source) else f", set in {origin}"
            # A check of the whole config, or of a list's items: the message says what is wrong.
            got = "" if not loc or value is _ITEMS else f" (got {_echo(value)})"
            lines.append(f"  {key}: {message}{got}{where}")
        raise ConfigError(f"{source}: invalid configuration\n" + "\n".join(lines)) from None


#: The value of an error about every item of a list, which no one value shows.
_ITEMS = object()


def _readable_errors(errors: list[dict]) -> list[tuple[tuple, str, str, object]]:
    """(loc, type, message, value) of pydantic's ``errors``, in the terms of a YAML file: a list of too few
    values is one error on the list (pydantic reports each missing item), the items of a list that should each
    be a list are one error on it, and messages lose pydantic's "Value error, " prefix."""
    out: list[tuple[tuple, str, str, object]] = []
    seen: set[tuple] = set()
    # A list short of several values: pydantic reports each missing item; the last one says how many are due.
    due: dict[tuple, int] = {}
    for err in errors:
        loc = tuple(err["loc"])
        if err["type"] == "missing" and loc and isinstance(loc[-1], int) and isinstance(err.get("input"), list):
            due[loc[:-1]] = max(due.get(loc[:-1], 0), loc[-1] + 1)
    for err in errors:
        loc, kind, message, value = tuple(err["loc"]), err["type"], err["msg"], err.get("input")
        item = bool(loc) and isinstance(loc[-1], int)
        if kind == "missing" and item and loc[:-1] in due and isinstance(value, list):  # a tuple of 3 given 2
            # Not "missing" for _origin: the list is there, in the file that wrote it, only too short.
            loc, kind, message = loc[:-1], "too_short", f"expected {due[loc[:-1]]} values, got {len(value)}"
        elif kind in ("tuple_type", "list_type") and item:  # [x, y, z] where a list of points is expected
            loc, message, value = loc[:-1], "expected a list of lists (each item a list of values)", _ITEMS
        elif kind in ("tuple_type", "list_type"):
            message = "expected a list"
        elif kind == "too_long" and {"max_length", "actual_length"} <= set(err.get("ctx") or {}):
            message = f"expected at most {err['ctx']['max_length']} values, got {err['ctx']['actual_length']}"
        message = " ".join(message.removeprefix("Value error, ").split())
        if (loc, message) not in seen:
            seen.add((loc, message))
            out.append((loc, kind, message, value))
    return out


def load_config(path: str | Path) -> Config:
    """Read a YAML config; its keys override the paper's defaults."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(not_utf8(path, exc)) from None
    return config_from_text(text, source=str(path), base=path.resolve().parent)


def with_overrides(config: Config, section: str, **values: object) -> Config:
    """A copy of ``config`` with keys of one section replaced, validated like a file."""
    from pydantic import ValidationError

    raw = config.model_dump()
    raw[section] = {**raw[section], **values}
    try:
        return Config.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"{key}: {err['msg']} (got {_echo(err.get('input'))})") from None


#: Keys of ``scenarios`` that judge a run (the success test) rather than describe how its scenarios were drawn.
SUCCESS_KEYS = ("success_tolerance", "success_velocity", "success_samples")


def with_scenarios_of(config: Config, drawn: Config) -> Config:
    """``config`` with the ``scenarios`` keys that drew a scenario set taken from ``drawn``, the config stored with
    that set; the success test (``SUCCESS_KEYS``) stays ``config``'s.

    A run under a config of its own (``safeqp run --config``) simulates the scenarios file's scenarios, so its
    stored config says how those were drawn (seed, count, obstacles, ...), not what its own file would have drawn.
    """
    keys = drawn.scenarios.model_dump()
    for key in SUCCESS_KEYS:
        del keys[key]
    return with_overrides(config, "scenarios", **keys)  # validated whole: keys checked against other sections
