"""config.py: the paper's defaults (docs/method.md) and YAML loading. (Bad configs: a later table.)"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from safeqp_cli import Config, ConfigError, load_config
from safeqp_cli.analysis.compare import flatten
from safeqp_cli.config import (
    DEFAULT_URDF, SUCCESS_KEYS, ContactForceConfig, ImpactEnergyConfig, with_overrides, with_scenarios_of,
)


def test_defaults_are_the_papers():
    """Config() carries the values of docs/method.md."""
    cfg = Config()
    robot = cfg.robot
    assert robot.urdf == DEFAULT_URDF and Path(robot.urdf).is_file()
    assert robot.points == ("link01", "link02", "link03", "link04", "link05", "link06", "endeffector")
    assert robot.torque_limit is None  # the URDF's effort limits: 320 N m in urdf/myrobot.urdf
    assert robot.gravity == (0.0, 0.0, -9.81)
    assert robot.friction.viscous == (0.24150, 0.37328, 0.24150, 0.37328, 0.24150, 0.37328)
    assert robot.friction.coulomb == (0.31909, 0.18130, 0.31909, 0.18130, 0.31909, 0.18130)

    ctrl = cfg.controller
    assert (ctrl.stiffness, ctrl.damping, ctrl.approach_time, ctrl.regularization) == (175.0, 7.5, 2.5, 0.01)
    assert ctrl.spring_wrench == "point"
    assert ctrl.tasks == ()  # the paper's end-point task alone

    assert (cfg.human.stiffness, cfg.human.radius, cfg.human.damping) == (30000.0, 0.01, 0.1)

    lim = cfg.limits
    assert (lim.energy_safe, lim.distance_safe, lim.force_safe) == (3.0, 0.1, 150.0)
    assert lim.energy_slope == pytest.approx((10.0 - 3.0) / (0.5 - 0.1), abs=1e-12)

    cons = cfg.constraints
    assert [entry.type for entry in cons.safety] == ["impact_energy", "contact_force"]
    assert cons.safety == (ImpactEnergyConfig(), ContactForceConfig())
    impact, force = cons.safety
    assert not (impact.per_link or impact.predict) and impact.margin == 0 and impact.min_jacobian_norm == 0
    assert force.activation_distance == 0 and force.pose == "current" and force.margin == 0
    assert cons.formulation == "torque" and cons.torque_limit == "clip"

    sim = cfg.simulation
    assert (sim.dt, sim.duration, sim.samples) == (0.002, 5.0, 2501)

    sc = cfg.scenarios
    assert sc.count == 50
    assert (sc.goal_box_xy, sc.goal_box_z, sc.goal_min_xy, sc.goal_radius) == (2.5, (0.0, 2.5), 1.0, (1.5, 2.5))
    assert (sc.start_min_xy, sc.start_goal_distance, sc.joint_range) == (1.0, 2.0, math.pi)
    assert (sc.success_tolerance, sc.success_velocity, sc.success_samples) == (0.01, 0.01, 10)
    assert sc.obstacle_links == (2, 6)
    assert sc.explicit == ()


def test_yaml_overrides_one_key(tmp_path):
    """A YAML file overrides just the keys it names; everything else keeps the paper's value."""
    path = tmp_path / "study.yaml"
    path.write_text("controller:\n  stiffness: 200.0\nsimulation:\n  duration: 1.0\n")
    cfg = load_config(path)
    assert cfg.controller.stiffness == 200.0
    assert cfg.simulation.duration == 1.0 and cfg.simulation.samples == 501
    assert cfg.controller.damping == 7.5 and cfg.robot == Config().robot and cfg.limits == Config().limits


def test_relative_urdf_resolves_against_the_config_folder(tmp_path, monkeypatch):
    """robot.urdf relative to the YAML file's folder, whatever the working directory."""
    folder = tmp_path / "configs"
    folder.mkdir()
    path = folder / "robot.yaml"
    path.write_text("robot:\n  urdf: ../urdf/custom.urdf\n")
    elsewhere = tmp_path / "deep" / "elsewhere"
    elsewhere.mkdir(parents=True)
    monkeypatch.chdir(elsewhere)
    cfg = load_config(path)
    assert Path(cfg.robot.urdf) == (tmp_path / "urdf" / "custom.urdf").resolve()


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("controller:\n  stifness: 1.0\n", "controller.stifness"),
        ("limits:\n  force_safe: .nan\n", "limits.force_safe"),
        ("human:\n  radius: .inf\n", "human.radius"),
        ("nonsense: 1\n", "nonsense"),
    ],
)
def test_unknown_keys_and_nan_are_rejected(tmp_path, text, key):
    """Unknown keys and NaN / infinite numbers are ConfigErrors naming the dotted key (pydantic would
    otherwise drop unknown keys and accept NaN)."""
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(path)


CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def test_shipped_configs_load():
    """Every shipped config is valid; paper.yaml is Config() written out, and safest.yaml and the
    ablation's variants change only what their comments say (safest: the constraints alone)."""
    # Every YAML file but the data tables that configs refer to (body regions, human models).
    files = sorted(p for p in CONFIG_DIR.glob("**/*.yaml")
                   if p.name != "body_regions.yaml" and "humans" not in p.relative_to(CONFIG_DIR).parts)
    configs = {path.relative_to(CONFIG_DIR).as_posix(): load_config(path) for path in files}
    assert {"paper.yaml", "quick.yaml", "safest.yaml", "ablation/fresh.yaml",
            "ablation/two_obstacles.yaml"} <= set(configs)
    assert configs["paper.yaml"] == Config()
    safest = configs["safest.yaml"]
    assert safest.model_dump(exclude={"constraints"}) == Config().model_dump(exclude={"constraints"})
    assert safest.constraints.torque_limit == "qp" and safest.constraints.safety[0].per_link
    assert configs["ablation/fresh.yaml"].scenarios.seed != Config().scenarios.seed
    assert configs["ablation/two_obstacles.yaml"].scenarios.obstacles == 2
    # make reproduction's columns: each changes the one key its comment names
    paper = Config().model_dump()
    for name, (section, key, value) in {"paper_code": ("controller", "spring_wrench", "paper_code"),
                                        "second_draw": ("scenarios", "seed", 1),
                                        "dt1": ("simulation", "dt", 0.001)}.items():
        dumped = configs[f"reproduction/{name}.yaml"].model_dump()
        assert dumped[section].pop(key) == value and paper[section].get(key) != value
        assert dumped == {**paper, section: {k: v for k, v in paper[section].items() if k != key}}
    scenario50 = configs["reproduction/scenario50.yaml"].scenarios.explicit
    assert [tuple(s.obstacles[0]) for s in scenario50] == [(0.0, 0.0, 0.6), (0.0, 0.0, 0.605), (0.0, 0.0, 0.4)]
    for arm in ("ur5", "panda"):  # a preset with the constraints of safest.yaml, nothing else changed
        combined, preset = configs[f"robots/{arm}_safest.yaml"], configs[f"{arm}.yaml"]
        # the preset's own constraint key, its degenerate-contact test, is kept
        assert preset.constraints.degenerate_singular_value > 0
        assert combined.constraints == safest.constraints.model_copy(
            update={"degenerate_singular_value": preset.constraints.degenerate_singular_value})
        assert combined.model_dump(exclude={"constraints"}) == \
            configs[f"{arm}.yaml"].model_dump(exclude={"constraints"})


def changed_options(base: str, variant: str) -> dict:
    """{flattened key: value} of config ``variant`` where it differs from ``base`` (paths in configs/); the
    two must have the same keys."""
    flat, other = (flatten(load_config(CONFIG_DIR / name).model_dump()) for name in (base, variant))
    assert other.keys() == flat.keys(), variant
    return {k: other[k] for k in flat if other[k] != flat[k]}


def test_safest_without_configs_take_back_one_option_each():
    """configs/ablation/safest_without/NAME.yaml is safest.yaml with the one option its name says changed:
    kept in step with safest.yaml, so that each row of docs/heldout.md measures that option alone."""
    changed = {"energy_margin": "constraints.safety.0.margin", "per_link": "constraints.safety.0.per_link",
               "predict": "constraints.safety.0.predict", "axis_limit": "constraints.safety.0.axis_limit",
               "force_margin": "constraints.safety.1.margin", "precontact": "constraints.safety.1.activation_distance",
               "force_pose": "constraints.safety.1.pose",
               "torque_box": "constraints.torque_limit", "prediction_passes": "constraints.prediction_passes"}
    files = sorted((CONFIG_DIR / "ablation" / "safest_without").glob("*.yaml"))
    assert sorted(p.stem for p in files) == sorted(changed)
    for path in files:
        assert list(changed_options("safest.yaml", f"ablation/safest_without/{path.name}")) == [changed[path.stem]], \
            path.name


def test_safest_neighbours_differ_from_safest_by_their_options():
    """The configs beside safest.yaml on the pages differ from it, or from their own preset's safest, only by
    the options their name says: the normal guard (safest_normal_guard), the torque norm with the guard
    (safest_torque, the combination as it was chosen), the velocity limit at 8 rad/s (safest_cap8), no
    velocity rows (safest_uncapped) or no early force rows (safest_without/precontact and the standing
    human's)."""
    safest = load_config(CONFIG_DIR / "safest.yaml")
    assert safest.constraints.correction_metric == "inertia"
    assert safest.constraints.safety[1].normal_guard == 0
    guard = {"constraints.safety.1.normal_guard": 0.002}
    pairs = [("safest.yaml", "ablation/safest_normal_guard.yaml", guard)]
    chosen = {**guard, "constraints.correction_metric": "torque"}
    pairs += [("safest.yaml", "ablation/safest_torque.yaml", chosen)]
    pairs += [(f"robots/{arm}_safest.yaml", f"robots/{arm}_safest_torque.yaml", chosen) for arm in ("ur5", "panda")]
    pairs += [(f"human_study/{h}_safest.yaml", f"human_study/{h}_safest_torque.yaml", chosen)
              for h in ("standing", "walk_0.5", "walk_1.6")]
    pairs += [("safest.yaml", "ablation/safest_cap8.yaml", {"constraints.safety.2.limit": 8.0})]
    early = {"constraints.safety.1.activation_distance": 0.0}
    pairs += [("safest.yaml", "ablation/safest_without/precontact.yaml", early),
              ("human_study/standing_safest.yaml", "human_study/standing_without_precontact.yaml", early)]
    for base, neighbour, options in pairs:
        assert changed_options(base, neighbour) == options, neighbour
    uncapped = load_config(CONFIG_DIR / "ablation" / "safest_uncapped.yaml")
    assert [c.type for c in safest.constraints.safety] == ["impact_energy", "contact_force", "joint_velocity"]
    assert uncapped.constraints.safety == safest.constraints.safety[:2]
    assert with_overrides(uncapped, "constraints", safety=safest.constraints.model_dump()["safety"]) == safest


def test_extends_merges_files_below_this_one(tmp_path):
    """extends: mappings merge key by key in order, lists are replaced, paths resolve in their own file's folder,
    and a file may not extend itself."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "robot.yaml").write_text("robot: {urdf: arm.urdf, torque_limit: 50.0}\n"
                                                "limits: {force_safe: 100.0, energy_safe: 2.0}\n")
    (tmp_path / "limits.yaml").write_text("limits: {force_safe: 120.0}\nscenarios: {obstacle_links: [3, 4]}\n")
    (tmp_path / "top.yaml").write_text("extends: [sub/robot.yaml, limits.yaml]\nscenarios: {obstacle_links: [2, 2]}\n")
    config = load_config(tmp_path / "top.yaml")
    assert config.robot.urdf == (tmp_path / "sub" / "arm.urdf").resolve() and config.robot.torque_limit == 50.0
    assert (config.limits.force_safe, config.limits.energy_safe) == (120.0, 2.0)
    assert config.scenarios.obstacle_links == (2, 2)
    assert "extends:" not in config.to_yaml()  # the stored config is the merged one
    (tmp_path / "loop.yaml").write_text("extends: loop2.yaml\n")
    (tmp_path / "loop2.yaml").write_text("extends: loop.yaml\n")
    with pytest.raises(ConfigError, match="extends: loop.yaml extends itself"):
        load_config(tmp_path / "loop.yaml")
    (tmp_path / "missing.yaml").write_text("extends: nowhere.yaml\n")
    with pytest.raises(ConfigError, match="extends: cannot read .*nowhere.yaml"):
        load_config(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("extends: {a: 1}\n")
    with pytest.raises(ConfigError, match="extends: expected a file name or a list"):
        load_config(tmp_path / "bad.yaml")


def test_an_error_names_the_file_that_set_the_key(tmp_path):
    """A bad value from an extends parent or a human model file is reported with that file; a long value is cut."""
    (tmp_path / "parent.yaml").write_text("simulation: {duration: abc}\nlimits: {energy_saf: 3}\n")
    (tmp_path / "child.yaml").write_text("extends: parent.yaml\nlimits: {force_safe: -1}\n")
    with pytest.raises(ConfigError) as caught:
        load_config(tmp_path / "child.yaml")
    lines = str(caught.value).splitlines()
    parent = str((tmp_path / "parent.yaml").resolve())
    assert lines[0] == f"{tmp_path / 'child.yaml'}: invalid configuration"
    by_key = {line.split(":")[0].strip(): line for line in lines[1:]}
    assert sorted(by_key) == ["limits.energy_saf", "limits.force_safe", "simulation.duration"]
    assert by_key["simulation.duration"].endswith(f", set in {parent}") and by_key["limits.energy_saf"].endswith(parent)
    assert "set in" not in by_key["limits.force_safe"]  # the child's own key
    (tmp_path / "body.yaml").write_text("parts:\n  - {name: head, region: skul, center: [0, 0, 1.6], radius: 0.1}\n")
    (tmp_path / "human.yaml").write_text("human: {model: body.yaml}\n")
    with pytest.raises(ConfigError, match=r"human.model.parts.0.region: .*\(got 'skul'\), set in .*body.yaml"):
        load_config(tmp_path / "human.yaml")
    # A limit the validators copy into the parts is not the model file's, and a child's override is the child's.
    (tmp_path / "body.yaml").write_text("parts:\n  - {name: head, region: face, center: [0, 0, 1.6], radius: 0.1}\n")
    (tmp_path / "limited.yaml").write_text("extends: human.yaml\nlimits: {force_safe: -1}\n")
    with pytest.raises(ConfigError) as caught:
        load_config(tmp_path / "limited.yaml")
    assert "force_safe" in str(caught.value) and "set in" not in str(caught.value)
    (tmp_path / "override.yaml").write_text("extends: parent.yaml\nsimulation: {duration: xyz}\n")
    with pytest.raises(ConfigError, match=r"simulation.duration: .*'xyz'\)$") as caught:
        load_config(tmp_path / "override.yaml")
    assert "duration" in str(caught.value) and "set in" not in str(caught.value).split("duration")[1].split("\n")[0]
    (tmp_path / "long.yaml").write_text(yaml.safe_dump({"limits": {"energy_saf": "x" * 5000}}))
    with pytest.raises(ConfigError) as caught:
        load_config(tmp_path / "long.yaml")
    assert len(str(caught.value)) < 500 and "(5002 characters)" in str(caught.value)


def test_controller_tasks(tmp_path):
    """controller.tasks: a list of entries chosen by their type, with their defaults and units; written into
    Config.to_yaml and read back, and left out of it when empty, so that a study without tasks writes the config
    text, and so the content hashes, it wrote before tasks existed."""
    from safeqp_cli.config import OrientationTaskConfig, PostureTaskConfig, config_from_text

    config = config_from_text("controller:\n  tasks:\n    - {type: posture, nominal: [0, 1, 2, 3, 4, 5]}\n"
                              "    - {type: orientation, stiffness: 80, rpy: [0.1, 0.2, 0.3]}\n")
    posture, orientation = config.controller.tasks
    assert posture == PostureTaskConfig(nominal=(0.0, 1.0, 2.0, 3.0, 4.0, 5.0))
    assert (posture.stiffness, posture.damping, posture.weight) == (20.0, 0.0, 1.0)
    assert orientation == OrientationTaskConfig(stiffness=80.0, rpy=(0.1, 0.2, 0.3))
    assert (orientation.damping, orientation.weight) == (0.0, 1.0)
    assert config_from_text(config.to_yaml()) == config
    assert "tasks" not in yaml.safe_load(Config().to_yaml())["controller"]
    assert yaml.safe_load(config.to_yaml())["controller"]["tasks"][1]["type"] == "orientation"


def test_correction_metric(tmp_path):
    """constraints.correction_metric: torque (the paper's) or inertia; left out of Config.to_yaml at its default
    (a study that does not set it writes the config text, and so the content hashes, it wrote before the key),
    written and read back when set, with added tasks too."""
    from safeqp_cli.config import config_from_text

    assert Config().constraints.correction_metric == "torque"
    assert "correction_metric" not in yaml.safe_load(Config().to_yaml())["constraints"]
    config = config_from_text("constraints:\n  correction_metric: inertia\n")
    assert yaml.safe_load(config.to_yaml())["constraints"]["correction_metric"] == "inertia"
    assert config_from_text(config.to_yaml()) == config
    with pytest.raises(ConfigError, match="correction_metric"):
        config_from_text("constraints:\n  correction_metric: mass\n")
    with_tasks = config_from_text("constraints:\n  correction_metric: inertia\ncontroller:\n  tasks:\n"
                                  "    - {type: posture}\n")
    assert with_tasks.constraints.correction_metric == "inertia" and with_tasks.controller.tasks




@pytest.mark.parametrize(("radii", "message"), [
    (-0.01, ">= 0"), ((0.05,) * 5 + (-0.01,), ">= 0"), ((0.05, 0.05), "2 radii given, but robot.points makes 6 links"),
    (math.nan, "finite"), (True, "true/false"),
])
def test_bad_radii_are_rejected(radii, message):
    """robot.radii: finite, >= 0 [m], one value or one per link; the error names the key."""
    from safeqp_cli.config import with_overrides

    with pytest.raises(ConfigError, match=r"robot\.radii.*" + message):
        with_overrides(Config(), "robot", radii=radii)


def test_radii_one_value_or_one_per_link():
    """One value is every link's radius; a list is one per link (N = points - 1); the default 0 is the wire, and
    is left out of the stored config text (OMITTED_AT_DEFAULT), so files of studies without radii do not change."""
    from safeqp_cli.config import RobotConfig, with_overrides

    assert RobotConfig().link_radii == (0.0,) * 6
    assert RobotConfig(radii=0.05).link_radii == (0.05,) * 6
    assert RobotConfig(points=("link01", "link02", "link03"), radii=(0.1, 0.2)).link_radii == (0.1, 0.2)
    assert "radii" not in Config().to_yaml()
    assert "radii: 0.05" in with_overrides(Config(), "robot", radii=0.05).to_yaml()


def test_a_key_given_twice_is_refused_in_the_file_that_repeats_it(tmp_path):
    """PyYAML would keep the second value silently; the config, an extends parent and a model file all refuse it."""
    (tmp_path / "twice.yaml").write_text("limits:\n  force_safe: 150\n  force_safe: 100\n")
    with pytest.raises(ConfigError,
                       match=r"twice.yaml: not valid YAML: line 3, .*'force_safe' twice \(first on line 2\)"):
        load_config(tmp_path / "twice.yaml")
    (tmp_path / "child.yaml").write_text("extends: twice.yaml\nlimits: {energy_safe: 2}\n")
    with pytest.raises(ConfigError, match=r"twice.yaml: not valid YAML: line 3, .*'force_safe' twice"):
        load_config(tmp_path / "child.yaml")
    (tmp_path / "body.yaml").write_text("parts:\n  - {name: head, name: face, center: [0, 0, 1.6], radius: 0.1}\n")
    (tmp_path / "human.yaml").write_text("human: {model: body.yaml}\n")
    message = r"human.model: .*body.yaml is not valid YAML \(line 2, column 18: found the key 'name' twice"
    with pytest.raises(ConfigError, match=message):
        load_config(tmp_path / "human.yaml")


def test_a_run_config_takes_the_scenario_draw_of_its_scenarios_file():
    drawn = with_overrides(Config(), "scenarios", seed=1, count=200, obstacles=2, human_speed=1.6)
    own = with_overrides(with_overrides(Config(), "scenarios", seed=0, count=50, success_tolerance=0.02,
                                        success_velocity=0.05, success_samples=3), "simulation", duration=8.0)
    run = with_scenarios_of(own, drawn)
    judged = {key: getattr(own.scenarios, key) for key in SUCCESS_KEYS}
    assert run.scenarios == drawn.scenarios.model_copy(update=judged)
    assert (run.scenarios.seed, run.scenarios.count, run.scenarios.obstacles,
            run.scenarios.human_speed) == (1, 200, 2, 1.6)
    assert run.simulation.duration == 8.0  # every other section is the run's own
    assert run.model_copy(update={"scenarios": own.scenarios}) == own
    assert with_scenarios_of(drawn, drawn) == drawn


@pytest.mark.parametrize("text, line", [
    ("robot: {gravity: [0, -9.81]}", "robot.gravity: expected 3 values, got 2 (got [0, -9.81])"),
    ("robot: {gravity: [1]}", "robot.gravity: expected 3 values, got 1 (got [1])"),
    ("robot: {gravity: []}", "robot.gravity: expected 3 values, got 0 (got [])"),
    ("robot: {gravity: [0, 0, -9.81, 1]}", "robot.gravity: expected at most 3 values, got 4 (got [0, 0, -9.81, 1])"),
    ("scenarios: {explicit: [{q0: [0, 0, 0, 0, 0, 0], goal: [1, 2, 3], obstacles: [0.6, 0.17, 0.15]}]}",
     "scenarios.explicit.0.obstacles: expected a list of lists (each item a list of values)"),
    ("constraints: {safety: }", "constraints.safety: expected a list (got None)"),
    ("limits: {mass_model: reduced}",
     "(top level): limits.mass_model: reduced needs human.mass [kg] (or a limits.body_region, which sets it)"),
])
def test_validation_errors_read_in_the_terms_of_a_yaml_file(text, line):
    """One line per mistake, in YAML's terms: a list of too few values (pydantic: each missing item "Field
    required"), a flat point where a list of points is due (an error per number), no "Value error," prefix and
    no echo of the whole config for a check of the whole config."""
    from safeqp_cli.config import config_from_text

    with pytest.raises(ConfigError) as caught:
        config_from_text(text)
    assert str(caught.value).splitlines()[1:] == [f"  {line}"]


def test_a_list_too_short_in_an_extends_parent_names_that_file(tmp_path):
    (tmp_path / "base.yaml").write_text("robot: {gravity: [0, -9.81]}\n")
    (tmp_path / "child.yaml").write_text("extends: base.yaml\n")
    with pytest.raises(ConfigError, match=r"robot.gravity: expected 3 values, got 2 \(got \[0, -9.81\]\), set in .*base.yaml"):
        load_config(tmp_path / "child.yaml")
