"""Faults and bad inputs that safeqp must survive (docs/faults.md lists each with what it gets).

Bad configs, URDFs and HDF5 files end with exit code 2, a message naming the file and the key to fix,
no traceback and no output; existing results are never replaced silently; a run or search killed at
any moment leaves a readable file and resumes to the same result; a failing QP or a diverging state
ends one sample or one scenario, never the batch. Tiny studies only: explicit scenarios of 0.3 s,
relaxed success tests on short free motions; the subprocess studies run for a few seconds.
"""

from __future__ import annotations

import datetime as dt
import errno
import importlib.metadata
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

import safeqp_cli
import safeqp_cli.analysis
import safeqp_cli.scenarios
import safeqp_cli.simulation
import safeqp_cli.study
from safeqp_cli import qp
from safeqp_cli.cli import app

from cli_helpers import assert_usage_error, interrupt_search_at, invoke
from safeqp_cli.config import DEFAULT_URDF, config_from_text, load_config
from safeqp_cli.controller import fallback_torque
from safeqp_cli.interrupts import interruptible
from safeqp_cli.qp import QPStatus
from safeqp_cli.store.runs import TIMING_ATTRS
from safeqp_cli.robot import compute_state, end_effector_position
from safeqp_cli.store import read_run, read_scenarios

ARMS = ("without", "with")
#: Start and goal of configs/quick.yaml, and its three obstacles (on links 6, 4 and 3 of the free motion).
QUICK = yaml.safe_load((Path(__file__).resolve().parent.parent / "configs" / "quick.yaml").read_text())
QUICK_EXPLICIT = QUICK["scenarios"]["explicit"]
#: Longest wait for a subprocess to reach a state or to end [s]; only reached when something is broken.
TIMEOUT = 90.0




def listing(folder: Path) -> dict[str, bytes]:
    """{relative path: bytes} of every file under ``folder``."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def checkpoints(parts: Path) -> list[str]:
    """The scenario checkpoints ``<arm>/sNNN.h5`` in a run's .parts folder."""
    return sorted(f"{p.parent.name}/{p.name}" for p in parts.glob("*/s*.h5"))


def wait_for(condition, proc: subprocess.Popen, what: str) -> None:
    """Poll ``condition()`` every 10 ms until it holds or ``proc`` ends."""
    deadline = time.monotonic() + TIMEOUT
    while not condition() and proc.poll() is None:
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.01)


def safeqp_process(*args, cwd: Path, new_session: bool = False) -> subprocess.Popen:
    """``python -m safeqp_cli.cli ARGS`` as a real process."""
    env = {**os.environ, "NO_COLOR": "1", "COLUMNS": "240"}
    return subprocess.Popen([sys.executable, "-m", "safeqp_cli.cli", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=new_session)


@pytest.fixture
def no_simulation(monkeypatch):
    """Any simulation (search try or run) fails the test: the command must stop before simulating."""

    def forbidden(*args, **kwargs):
        raise AssertionError("a simulation was started")

    monkeypatch.setattr(safeqp_cli.simulation, "simulate", forbidden)
    monkeypatch.setattr(safeqp_cli.simulation, "simulate_many", forbidden)
    monkeypatch.setattr(safeqp_cli.study, "simulate_many", forbidden)
    monkeypatch.setattr(safeqp_cli.scenarios, "search_scenarios", forbidden)


@pytest.fixture(scope="module")
def study(tmp_path_factory, write_config, wire_scenarios):
    """The small explicit study (3 scenarios of 0.3 s, 1, 2 and 0 obstacles): config, scenarios and run files."""
    folder = tmp_path_factory.mktemp("faults_study")
    config = write_config(folder / "study.yaml", explicit=wire_scenarios, seed=3)
    scen, run = folder / "scenarios.h5", folder / "run.h5"
    assert invoke("find-scenarios", config, "-o", scen).exit_code == 0
    result = invoke("run", "-s", scen, "-o", run, "-j", "1")
    assert result.exit_code == 0, result.text
    return dict(folder=folder, config=config, scenarios=scen, run=run)


def _copy(study, tmp_path, *names):
    return [Path(shutil.copy(study[name], tmp_path / study[name].name)) for name in names]


# ----------------------------------------------------------------------------- bad configs

#: (id, YAML text or None for a missing file, fragments the message must hold). Every case fails
#: before any simulation; the dotted key is the one to fix.
BAD_CONFIGS = [
    ("yaml-syntax", "simulation:\n  duration: [0.3\n", ["not valid YAML", "line 3"]),
    ("duplicate-key", "simulation:\n  duration: 1.5\n  duration: 3\n",
     ["line 3", "'duration' twice", "first on line 2"]),
    ("missing-file", None, ["cannot read config file"]),
    ("top-level-list", "- simulation\n- limits\n", ["expected a mapping of sections"]),
    ("unknown-section", "limts:\n  energy_safe: 3\n", ["limts", "Extra inputs are not permitted"]),
    ("unknown-key", "limits: {energy_saf: 3}\n", ["limits.energy_saf", "Extra inputs are not permitted"]),
    ("number-as-text", "simulation: {dt: fast}\n", ["simulation.dt"]),
    ("section-not-a-mapping", "human: 3\n", ["human", "valid dictionary"]),
    ("list-for-number", "controller: {stiffness: [1, 2]}\n", ["controller.stiffness"]),
    ("nan", "limits: {energy_safe: .nan}\n", ["limits.energy_safe", "finite number"]),
    ("inf", "human: {stiffness: .inf}\n", ["human.stiffness", "finite number"]),
    ("minus-inf", "limits: {force_safe: -.inf}\n", ["limits.force_safe", "finite number"]),
    ("dt-zero", "simulation: {dt: 0}\n", ["simulation.dt", "greater than 0"]),
    ("dt-negative", "simulation: {dt: -0.002}\n", ["simulation.dt", "greater than 0"]),
    ("duration-below-dt", "simulation: {dt: 0.01, duration: 0.005}\n", ["simulation.duration", "one time step"]),
    ("limit-negative", "limits: {force_safe: -150}\n", ["limits.force_safe", "greater than 0"]),
    ("limit-zero", "limits: {energy_safe: 0}\n", ["limits.energy_safe", "greater than 0"]),
    ("radius-zero", "human: {radius: 0}\n", ["human.radius", "greater than 0"]),
    ("radius-negative", "human: {radius: -0.01}\n", ["human.radius", "greater than 0"]),
    ("stiffness-negative", "controller: {stiffness: -175}\n", ["controller.stiffness", "greater than 0"]),
    ("human-stiffness-zero", "human: {stiffness: 0}\n", ["human.stiffness", "greater than 0"]),
    ("max-velocity-zero", "simulation: {max_joint_velocity: 0}\n", ["simulation.max_joint_velocity"]),
    ("count-zero", "scenarios: {count: 0}\n", ["scenarios.count", "greater than or equal to 1"]),
    ("count-true", "scenarios: {count: true}\n", ["scenarios.count", "true/false"]),
    ("obstacles-zero", "scenarios: {obstacles: 0}\n", ["scenarios.obstacles", "greater than or equal to 1"]),
    ("obstacles-past-samples", "scenarios: {obstacles: 2502}\n", ["scenarios.obstacles = 2502", "2501 samples"]),
    ("gravity-of-2", "robot: {gravity: [0, -9.81]}\n", ["robot.gravity"]),
    ("gravity-bool", "robot: {gravity: [0, 0, true]}\n", ["robot.gravity", "true/false"]),
    ("goal-box-z-of-3", "scenarios: {goal_box_z: [0, 1, 2]}\n", ["scenarios.goal_box_z", "expected at most 2 values, got 3"]),
    ("goal-radius-reversed", "scenarios: {goal_radius: [2.5, 1.5]}\n", ["scenarios.goal_radius", "lo < hi"]),
    ("goal-box-z-reversed", "scenarios: {goal_box_z: [2.5, 0.0]}\n", ["scenarios.goal_box_z", "lo <= hi"]),
    ("duration-beyond-storage", "simulation: {duration: 1.0e+12}\n", ["simulation.duration", "at most 1e+07"]),
    ("seed-beyond-64-bits", "scenarios: {seed: 100000000000000000000000}\n", ["scenarios.seed", "less than or equal"]),
    ("max-iter-beyond-int", "solver: {max_iter: 100000000000000000000000}\n",
     ["solver.max_iter", "less than or equal"]),
    ("obstacle-link-0", "scenarios: {obstacle_links: [0, 6]}\n", ["scenarios.obstacle_links"]),
    ("obstacle-link-past-robot", "scenarios: {obstacle_links: [2, 9]}\n", ["scenarios.obstacle_links", "6 links"]),
    ("friction-of-3", "robot: {friction: {viscous: [0.1, 0.1, 0.1]}}\n",
     ["robot.friction.viscous", "3 values given", "6 joints"]),
    ("friction-of-7", "robot: {friction: {coulomb: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}}\n",
     ["robot.friction.coulomb", "7 values given", "6 joints"]),
    ("friction-negative", "robot: {friction: {viscous: [-0.1, 0, 0, 0, 0, 0]}}\n", ["robot.friction.viscous", ">= 0"]),
    ("one-wire-point", "robot: {points: [link01]}\n", ["robot.points", "two wire points"]),
    ("radius-negative", "robot: {radii: -0.05}\n", ["robot.radii", ">= 0"]),
    ("radii-of-3", "robot: {radii: [0.05, 0.05, 0.05]}\n", ["robot.radii", "3 radii given", "6 links"]),
    ("seed-negative", "scenarios: {seed: -1}\n", ["scenarios.seed", "greater than or equal to 0"]),
    ("seed-fraction", "scenarios: {seed: 1.5}\n", ["scenarios.seed", "valid integer"]),
    ("seed-text", "scenarios: {seed: abc}\n", ["scenarios.seed", "valid integer"]),
    ("seed-true", "scenarios: {seed: true}\n", ["scenarios.seed", "true/false"]),
    ("limit-true", "limits: {energy_safe: true}\n", ["limits.energy_safe", "true/false"]),
    ("solver-unknown", "solver: {name: osqp}\n", ["solver.name"]),
    ("formulation-typo", "constraints: {formulation: torgue}\n", ["constraints.formulation"]),
    ("task-type-unknown", "controller: {tasks: [{type: pose}]}\n", ["controller.tasks.0", "'posture', 'orientation'"]),
    ("task-stiffness-negative", "controller: {tasks: [{type: posture, stiffness: -1}]}\n",
     ["controller.tasks.0.posture.stiffness", "greater than or equal to 0"]),
    ("task-weight-zero", "controller: {tasks: [{type: orientation, weight: 0}]}\n",
     ["controller.tasks.0.orientation.weight", "greater than 0"]),
    ("task-unknown-key", "controller: {tasks: [{type: posture, gain: 1}]}\n",
     ["controller.tasks.0.posture.gain", "Extra inputs are not permitted"]),
    ("task-rpy-of-2", "controller: {tasks: [{type: orientation, rpy: [0, 1]}]}\n",
     ["controller.tasks.0.orientation.rpy"]),
    ("task-rpy-bool", "controller: {tasks: [{type: orientation, rpy: [0, 0, true]}]}\n",
     ["controller.tasks.0.orientation", "rpy: true/false"]),
    ("task-nominal-of-5", "controller: {tasks: [{type: posture, nominal: [0, 0, 0, 0, 0]}]}\n",
     ["controller.tasks.0.nominal: 5 values given", "6 joints"]),
    ("explicit-q0-of-5", "scenarios:\n  explicit:\n    - {q0: [0, 0, 0, 0, 0], goal: [1.5, 0, 0.5]}\n",
     ["scenarios.explicit.0.q0 has 5 values", "6 joints"]),
    ("explicit-goal-of-2", "scenarios:\n  explicit:\n    - {q0: [0, 0, 0, 0, 0, 0], goal: [1.5, 0]}\n",
     ["scenarios.explicit.0.goal"]),
]


@pytest.mark.parametrize("text, fragments", [case[1:] for case in BAD_CONFIGS], ids=[case[0] for case in BAD_CONFIGS])
def test_bad_config(tmp_path, no_simulation, text, fragments):
    cfg = tmp_path / "bad.yaml"
    if text is not None:
        cfg.write_text(text)
    out = tmp_path / "s.h5"
    result = invoke("find-scenarios", cfg, "--out", out)
    assert_usage_error(result, str(cfg), *fragments)
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if text is None else ["bad.yaml"])  # nothing written


#: Config files that are not text a config can be read from: (id, files {name: bytes}, fragments). The study
#: reads bad.yaml; the fragments name the file to fix.
BAD_CONFIG_FILES = [
    ("not-utf8", {"bad.yaml": b"simulation:\n  duration: 1.5 # \xe9\xff\n"}, ["bad.yaml is not UTF-8 text"]),
    ("extends-not-utf8", {"bad.yaml": b"extends: parent.yaml\n", "parent.yaml": b"\x89HDF\r\n\x1a\n\x00\xff"},
     ["bad.yaml: extends:", "parent.yaml is not UTF-8 text"]),
    ("model-not-utf8", {"bad.yaml": b"human:\n  model: body.yaml\n", "body.yaml": b"parts: \xff\n"},
     ["bad.yaml: human.model:", "body.yaml is not UTF-8 text"]),
    ("model-empty", {"bad.yaml": b"human:\n  model: body.yaml\n", "body.yaml": b""},
     ["bad.yaml: human.model:", "body.yaml is empty"]),
]


@pytest.mark.parametrize("files, fragments", [c[1:] for c in BAD_CONFIG_FILES], ids=[c[0] for c in BAD_CONFIG_FILES])
def test_bad_config_file(tmp_path, no_simulation, files, fragments):
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    result = invoke("find-scenarios", tmp_path / "bad.yaml", "--out", tmp_path / "s.h5")
    assert_usage_error(result, *fragments)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)


def test_yaml_1_1_exponent_without_a_dot_is_read_as_a_number(tmp_path):
    """PyYAML (YAML 1.1) reads ``1e-3`` as the string "1e-3"; the config still takes it as 0.001."""
    assert yaml.safe_load("dt: 1e-3")["dt"] == "1e-3"
    cfg = tmp_path / "short.yaml"
    explicit = [{"q0": QUICK_EXPLICIT[0]["q0"], "goal": QUICK_EXPLICIT[0]["goal"]}]
    cfg.write_text(yaml.safe_dump({"simulation": {"dt": "1e-3", "duration": "2e-2"}}).replace("'", "")
                   + yaml.safe_dump({"scenarios": {"explicit": explicit}}))
    assert "dt: 1e-3" in cfg.read_text()
    out = tmp_path / "s.h5"
    result = invoke("find-scenarios", cfg, "--out", out)
    assert result.exit_code == 0, result.text
    _, config, _ = read_scenarios(out)
    assert config.simulation.dt == 0.001 and type(config.simulation.dt) is float
    assert config.simulation.duration == 0.02 and config.simulation.samples == 21


def test_numbers_as_text_and_integral_floats_are_accepted():
    config = config_from_text("scenarios: {seed: '5', count: 2.0}\nsimulation: {dt: '0.004'}\n")
    assert (config.scenarios.seed, config.scenarios.count, config.simulation.dt) == (5, 2, 0.004)
    assert type(config.scenarios.seed) is int and type(config.scenarios.count) is int


def test_impossible_goal_region_ends_instead_of_looping(tmp_path, write_config):
    """A valid but empty goal region (no |goal| in the band inside the box) would make the rejection draws loop."""
    cfg = write_config(tmp_path / "empty_region.yaml", duration=0.1, goal_radius=[3.0, 4.0], goal_box_xy=1.0,
                       goal_box_z=[0.0, 1.0], count=1)

    class Hung(Exception):
        pass

    def hung(signum, frame):
        raise Hung("the goal draws did not stop")

    previous = signal.signal(signal.SIGALRM, hung)  # a loop that never ends fails the test instead of hanging it
    signal.setitimer(signal.ITIMER_REAL, 30.0)
    try:
        result = invoke("find-scenarios", cfg, "--out", tmp_path / "s.h5", "-j", "1")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert_usage_error(result, str(cfg), "scenarios.goal_radius", "goal region is empty")
    assert not (tmp_path / "s.h5").exists()


# ----------------------------------------------------------------------------- bad URDFs


def _urdf(tmp_path, name: str, edit) -> Path:
    path = tmp_path / name
    path.write_text(edit(DEFAULT_URDF.read_text()))
    return path


def _first_after(text: str, marker: str, old: str, new: str) -> str:
    """``text`` with the first ``old`` after ``marker`` replaced by ``new``."""
    at = text.index(marker)
    return text[:at] + text[at:].replace(old, new, 1)


BAD_URDFS = [
    ("missing", None, None, ["URDF file not found", "robot.urdf"]),
    ("not-xml", lambda t: "this is <not xml\n", None, ["not a readable XML file"]),
    ("xml-not-urdf", lambda t: '<?xml version="1.0"?>\n<machine/>\n', None, ["Pinocchio cannot build a model"]),
    ("unknown-frame", lambda t: t, ["link01", "link02", "hand"], ["robot.points", "frame 'hand'", "link06"]),
    ("link-across-two-bodies", lambda t: t, ["link01", "link03"],
     ["robot.points", "frame 'link01' -> frame 'link03'", "not fixed in one body"]),
    ("zero-length-link", lambda t: t, ["link01", "joint02", "link02"],
     ["robot.points", "frame 'joint02' -> frame 'link02'", "zero length"]),
    ("zero-mass", lambda t: _first_after(t, '<link name="link03">', '<mass value="5.0"/>', '<mass value="0.0"/>'),
     None, ["joint03", "mass 0.0 kg", "must be > 0"]),
    ("inertia-not-positive-definite",
     lambda t: _first_after(t, '<link name="link02">', 'ixx="0.1073"', 'ixx="-0.1073"'),
     None, ["joint02", "not positive definite"]),
    ("five-joints-six-frictions",
     lambda t: t.replace('<joint name="joint06" type="revolute">', '<joint name="joint06" type="fixed">'),
     None, ["robot.friction.viscous", "the default's 6 values", "5 joints"]),
]


@pytest.mark.parametrize("edit, points, fragments", [c[1:] for c in BAD_URDFS], ids=[c[0] for c in BAD_URDFS])
def test_bad_urdf(tmp_path, write_config, wire_scenarios, no_simulation, edit, points, fragments):
    urdf = tmp_path / "robot.urdf" if edit is None else _urdf(tmp_path, "robot.urdf", edit)
    robot = {"urdf": "robot.urdf"} | ({"points": points} if points else {})  # relative to the config's folder
    cfg = write_config(tmp_path / "cfg.yaml", explicit=wire_scenarios, sections={"robot": robot})
    before = sorted(p.name for p in tmp_path.iterdir())
    result = invoke("find-scenarios", cfg, "--out", tmp_path / "new" / "s.h5")
    assert_usage_error(result, str(cfg), str(urdf), *fragments)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # not even the --out folder


def test_bad_urdf_in_a_run_config_override(tmp_path, study, write_config, no_simulation):
    (scen,) = _copy(study, tmp_path, "scenarios")
    _urdf(tmp_path, "robot.urdf", lambda t: t.replace('<joint name="joint06" type="revolute">',
                                                      '<joint name="joint06" type="fixed">'))
    cfg = write_config(tmp_path / "override.yaml", sections={"robot": {"urdf": "robot.urdf"}})
    result = invoke("run", "-s", scen, "-c", cfg, "-o", tmp_path / "run.h5")
    assert_usage_error(result, str(cfg), "robot.friction.viscous", "5 joints")
    assert not (tmp_path / "run.h5").exists() and not (tmp_path / "run.h5.parts").exists()


def test_run_of_scenarios_whose_urdf_path_is_gone_runs_their_stored_urdf(tmp_path, write_config, wire_scenarios):
    """Scenarios whose URDF is no longer where their stored config says (another checkout or machine) run on
    the URDF text the file holds, in the workers too (2 of them), and the run file holds that text."""
    text = _urdf(tmp_path, "robot.urdf", lambda t: t).read_text()
    cfg = write_config(tmp_path / "cfg.yaml", explicit=wire_scenarios, sections={"robot": {"urdf": "robot.urdf"}})
    scen = tmp_path / "scenarios.h5"
    assert invoke("find-scenarios", cfg, "--out", scen).exit_code == 0
    (tmp_path / "robot.urdf").unlink()
    result = invoke("run", "-s", scen, "-o", tmp_path / "run.h5", "-j", "2", "--without-constraints")
    assert result.exit_code == 0, result.text
    assert "another URDF" not in result.text
    assert read_run(tmp_path / "run.h5").robot_urdf == text


def test_run_of_older_scenarios_whose_stored_urdf_is_gone(tmp_path, write_config, wire_scenarios, no_simulation):
    """A scenarios file of a safeqp that did not store the URDF, whose URDF is gone: the error names the
    stored config and the missing file and says to pass --config."""
    _urdf(tmp_path, "robot.urdf", lambda t: t)
    cfg = write_config(tmp_path / "cfg.yaml", explicit=wire_scenarios, sections={"robot": {"urdf": "robot.urdf"}})
    scen = tmp_path / "scenarios.h5"
    assert invoke("find-scenarios", cfg, "--out", scen).exit_code == 0
    with h5py.File(scen, "r+") as f:
        del f["robot_urdf"]
    (tmp_path / "robot.urdf").unlink()
    result = invoke("run", "-s", scen, "-o", tmp_path / "run.h5")
    assert_usage_error(result, f"{scen}:/config", str(tmp_path / "robot.urdf"), "URDF file not found",
                       "another checkout", "--config")
    assert not (tmp_path / "run.h5").exists()


# ----------------------------------------------------------------------------- bad HDF5 inputs


def _bad_h5(kind: str, real: Path, path: Path) -> Path:
    if kind == "text":
        path.write_text("q0, goal\n1.0, 2.0\n")
    elif kind == "truncated":
        data = real.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "foreign":
        with h5py.File(path, "w") as f:
            f["q0"] = np.zeros((3, 6))
            f.attrs["creator"] = "another tool"
    elif kind == "bad-config":  # a safeqp scenarios file whose stored config no longer validates
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            del f["config"]
            f["config"] = "limits: {energy_saf: 3}\n"
    elif kind == "config-not-text":  # a config dataset that is no UTF-8 text
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            del f["config"]
            f["config"] = np.void(b"\xff\xfe binary")
    elif kind == "mismatched-rows":  # a scenarios group whose datasets disagree on the count
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            goal = f["scenarios/goal"][()]
            del f["scenarios/goal"]
            f["scenarios/goal"] = goal[:-1]
    elif kind == "no-q0":  # a scenarios group without its starts
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            del f["scenarios/q0"]
    elif kind == "short-trace":  # one field of a trace cut short
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            t = f["with/s000/t"][()]
            del f["with/s000/t"]
            f["with/s000/t"] = t[:10]
    elif kind == "stray-group":  # a group in an arm that is no scenario
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            f.create_group("with/notes")
    elif kind == "not-finite":  # a start that is not a number
        shutil.copy(real, path)
        with h5py.File(path, "a") as f:
            f["scenarios/q0"][0, 0] = np.nan
    elif kind == "damaged":  # the header opens, the compressed chunks in the middle do not
        data = bytearray(real.read_bytes())
        data[len(data) // 4: 3 * len(data) // 4] = b"\xff" * (3 * len(data) // 4 - len(data) // 4)
        path.write_bytes(bytes(data))
    return path


HDF5_CASES = [
    ("run", "text", ["not a readable HDF5 file"]),
    ("run", "truncated", ["not a readable HDF5 file", "truncated file"]),
    ("run", "foreign", ["not a safeqp-scenarios file", "no 'kind' attribute"]),
    ("run", "bad-config", [":/config: invalid configuration", "limits.energy_saf"]),
    ("analyze", "text", ["not a readable HDF5 file"]),
    ("analyze", "truncated", ["not a readable HDF5 file", "truncated file"]),
    ("analyze", "foreign", ["not a safeqp-run file", "no 'kind' attribute"]),
    ("analyze", "damaged", []),
    ("run", "config-not-text", ["'config' dataset is not the YAML text of a config"]),
    ("run", "mismatched-rows", ["datasets do not fit together", "2 goal"]),
    ("run", "not-finite", ["scenarios.0.q0", "not a finite number"]),
    ("analyze", "mismatched-rows", ["datasets do not fit together", "2 goal"]),
    ("analyze", "no-q0", ["the scenarios group lacks the dataset(s) 'q0'"]),
    ("run", "no-q0", ["the scenarios group lacks the dataset(s) 'q0'"]),
    ("analyze", "short-trace", ["/with/s000", "different sample counts"]),
    ("analyze", "stray-group", ["/with", "'notes' is not a scenario group"]),
    ("find-scenarios --resume", "foreign", ["not a safeqp-scenarios file", "no 'kind' attribute"]),
    ("find-scenarios --resume", "truncated", ["not a readable HDF5 file"]),
]


@pytest.mark.parametrize("command, kind, fragments", HDF5_CASES, ids=[f"{c}-{k}" for c, k, _ in HDF5_CASES])
def test_bad_hdf5_input(tmp_path, study, command, kind, fragments):
    real = study["run"] if command == "analyze" else study["scenarios"]
    bad = _bad_h5(kind, real, tmp_path / "input.h5")
    before = bad.read_bytes()
    if command == "run":
        result = invoke("run", "-s", bad, "-o", tmp_path / "run.h5", "-j", "1")
    elif command == "analyze":
        result = invoke("analyze", bad, "-o", tmp_path / "analysis")
    else:
        result = invoke("find-scenarios", study["config"], "-o", bad, "--resume")
    assert_usage_error(result, str(bad), *fragments)
    if kind == "damaged":
        assert re.search("damaged HDF5 file|cannot be read", result.text), result.text
    assert bad.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["input.h5"]


def test_run_over_a_run_file_of_other_scenarios(tmp_path, study):
    scen, run = _copy(study, tmp_path, "scenarios", "run")
    other = tmp_path / "other.h5"
    assert invoke("find-scenarios", study["config"], "-o", other, "--seed", "4").exit_code == 0
    before = run.read_bytes()
    for flags in ((), ("--with-constraints",), ("--resume",)):
        result = invoke("run", "-s", other, "-o", run, "-j", "1", *flags)
        assert_usage_error(result, str(run), "other scenarios", "--overwrite")
        assert run.read_bytes() == before
    assert not (tmp_path / "run.h5.parts").exists()


def test_analyze_a_run_file_with_no_arm(tmp_path, study):
    (run,) = _copy(study, tmp_path, "run")
    with h5py.File(run, "a") as f:
        for arm in ARMS:
            del f[arm]
    assert_usage_error(invoke("analyze", run, "-o", tmp_path / "analysis"), str(run), "holds no arm")
    assert not (tmp_path / "analysis").exists()


def test_analyze_a_run_with_no_scenario_finished(tmp_path, study, monkeypatch):
    """A run interrupted before its first scenario: a valid, empty index; nothing to analyse."""
    (scen,) = _copy(study, tmp_path, "scenarios")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(safeqp_cli.study, "run_arms", interrupted)
    assert invoke("run", "-s", scen, "-o", tmp_path / "run.h5", "-j", "1").exit_code == 130
    run = read_run(tmp_path / "run.h5")
    assert not run.complete and run.arms == {"without": [], "with": []}
    result = invoke("analyze", tmp_path / "run.h5", "-o", tmp_path / "analysis")
    assert_usage_error(result, "no scenario finished in every arm", "--resume")
    assert not (tmp_path / "analysis").exists()


def test_analyze_an_interrupted_run_moved_without_its_checkpoints(tmp_path, study, monkeypatch):
    (scen,) = _copy(study, tmp_path, "scenarios")
    real = safeqp_cli.study.run_arms

    def interrupted(*args, on_done, **kwargs):
        def done(*a):
            on_done(*a)
            raise KeyboardInterrupt

        return real(*args, on_done=done, **kwargs)

    monkeypatch.setattr(safeqp_cli.study, "run_arms", interrupted)
    assert invoke("run", "-s", scen, "-o", tmp_path / "run.h5", "-j", "1").exit_code == 130
    moved = tmp_path / "moved"
    moved.mkdir()
    shutil.copy(tmp_path / "run.h5", moved / "run.h5")  # the index alone: its links point at nothing
    result = invoke("analyze", moved / "run.h5", "-o", tmp_path / "analysis")
    assert_usage_error(result, str(moved / "run.h5"), "a scenario cannot be read")


def test_run_refuses_an_incomplete_scenarios_file(tmp_path, write_config, monkeypatch):
    cfg = write_config(tmp_path / "search.yaml", duration=0.2, count=3, seed=1, success_tolerance=100.0,
                       success_velocity=1e3)
    scen = tmp_path / "scenarios.h5"
    with pytest.MonkeyPatch.context() as patch:
        interrupt_search_at(patch, 2)
        assert invoke("find-scenarios", cfg, "-o", scen, "-j", "1").exit_code == 130
    partial, _, _ = read_scenarios(scen)
    assert not partial.complete and partial.accepted == 2
    result = invoke("run", "-s", scen, "-o", tmp_path / "run.h5", "-j", "1")
    assert_usage_error(result, str(scen), "interrupted scenario search (2 found so far)", "--resume")
    assert not (tmp_path / "run.h5").exists() and not (tmp_path / "run.h5.parts").exists()


# ----------------------------------------------------------------------------- outputs


@pytest.mark.parametrize("command", ["find-scenarios", "run", "analyze"])
def test_existing_output_is_never_replaced_silently(tmp_path, study, command):
    scen, run = _copy(study, tmp_path, "scenarios", "run")
    if command == "find-scenarios":
        args, target, fragment = ["find-scenarios", study["config"], "-o", scen, "--seed", "9"], scen, "exists"
    elif command == "run":
        args, target, fragment = ["run", "-s", scen, "-o", run, "-j", "1"], run, "already holds the arm"
    else:
        analysis = tmp_path / "analysis"
        assert invoke("analyze", run, "-o", analysis).exit_code == 0
        args, target, fragment = ["analyze", run, "-o", analysis], analysis / "tables.json", "exists"
    before = listing(tmp_path)
    result = invoke(*args)
    assert_usage_error(result, str(target), fragment, "--overwrite")
    assert listing(tmp_path) == before
    result = invoke(*args, "--overwrite")
    assert result.exit_code == 0, result.text
    if command == "find-scenarios":
        assert read_scenarios(scen)[0].seed == 9


def test_run_never_replaces_a_file_that_is_not_a_run(tmp_path, study):
    (scen,) = _copy(study, tmp_path, "scenarios")
    notes = tmp_path / "notes.h5"
    notes.write_text("my notes, not a run\n")
    result = invoke("run", "-s", scen, "-o", notes, "-j", "1")
    assert_usage_error(result, str(notes), "not a readable HDF5 file")
    assert notes.read_text() == "my notes, not a run\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.h5", "scenarios.h5"]


@pytest.mark.parametrize("command", ["find-scenarios", "run", "analyze"])
def test_output_folder_that_cannot_be_created(tmp_path, study, write_config, no_simulation, command):
    """--out under a regular file: reported before any simulation, and nothing else is written."""
    scen, run = _copy(study, tmp_path, "scenarios", "run")
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder\n")
    search = write_config(tmp_path / "search.yaml", duration=0.2, count=2, success_tolerance=100.0)
    target = blocker / "results" / ("analysis" if command == "analyze" else "out.h5")
    args = {"find-scenarios": ["find-scenarios", search, "-o", target, "-j", "1"],
            "run": ["run", "-s", scen, "-o", target, "-j", "1"],
            "analyze": ["analyze", run, "-o", target]}[command]
    before = listing(tmp_path)
    result = invoke(*args)
    # find-scenarios makes its folder only once the config and robot are checked, so it names what is in the way.
    expected = (f"{blocker} is not a folder; choose another --out",) if command == "find-scenarios" else \
        (str(blocker / "results"), "cannot write there")
    assert_usage_error(result, *expected)
    assert listing(tmp_path) == before


@pytest.mark.parametrize("where", ["folder", "pipe", "long-name", "the-scenarios"])
def test_output_that_cannot_be_a_file_is_refused_even_with_overwrite(tmp_path, study, no_simulation, where):
    """--overwrite replaces a result file only: never a folder or a device or pipe (as root, /dev/null)."""
    (scen,) = _copy(study, tmp_path, "scenarios")
    # 250 characters: a name the system takes (255 at most), but not NAME.parts beside it, whatever the
    # process id in the temporary name (a short pid would let .NAME.PID.tmp fit at 245).
    target = tmp_path / {"folder": "out", "pipe": "out.h5", "long-name": "x" * 247 + ".h5", "the-scenarios": "s"}[where]
    if where == "folder":
        target.mkdir()
    elif where == "pipe":
        os.mkfifo(target)
    elif where == "the-scenarios":
        target = scen
    fragment = {"folder": "a folder", "pipe": "not a regular file", "long-name": "name too long",
                "the-scenarios": "the scenarios file itself"}[where]
    for args in (["find-scenarios", study["config"], "-o", target, "--overwrite"],
                 ["run", "-s", scen, "-o", target, "-j", "1", "--overwrite"]):
        if where == "the-scenarios" and args[0] == "find-scenarios":
            continue  # rewriting one's own scenarios file is what --overwrite is for
        before = listing(tmp_path)
        assert_usage_error(invoke(*args), fragment)
        assert listing(tmp_path) == before
    if where == "pipe":
        assert target.is_fifo()


def test_executor_options_that_cannot_work_are_refused_before_any_work(tmp_path, study, no_simulation):
    (scen,) = _copy(study, tmp_path, "scenarios")
    assert_usage_error(invoke("run", "-s", scen, "-o", tmp_path / "r.h5", "--workers", "100000"),
                       "--workers 100000", "local worker processes")
    pytest.importorskip("distributed")
    assert_usage_error(invoke("run", "-s", scen, "-o", tmp_path / "r.h5", "--executor", "dask", "--scheduler",
                              "notaurl"), "--scheduler 'notaurl'", "tcp://HOST:PORT")
    assert_usage_error(invoke("run", "-s", scen, "-o", tmp_path / "r.h5", "--executor", "dask", "--scheduler",
                              "tcp://host:abc"), "--scheduler 'tcp://host:abc': its port is not a number")
    assert not (tmp_path / "r.h5").exists()


def _no_space(path):
    return OSError(errno.ENOSPC, "No space left on device", str(path))


def test_run_on_a_full_device_keeps_its_checkpoints_and_resumes(tmp_path, study, monkeypatch, h5_dump,
                                                                 assert_same_datasets):
    """A device that fills up at the third checkpoint of a run ends it with exit code 1 and a message that names
    the file and --resume, not a traceback; the two scenarios checkpointed before stay, and --resume, once there
    is space, gives the uninterrupted run's datasets."""
    from safeqp_cli.store.runs import RunWriter, read_run

    (scen,) = _copy(study, tmp_path, "scenarios")
    out = tmp_path / "run.h5"
    real, calls = RunWriter.save_encoded, []

    def filling(self, arm, index, blob):
        calls.append((arm, index))
        if len(calls) == 3:
            raise _no_space(self._part(arm, index))
        real(self, arm, index, blob)

    monkeypatch.setattr(RunWriter, "save_encoded", filling)
    result = invoke("run", "-s", scen, "-o", out, "-j", "1")
    assert result.exit_code == 1, result.text
    assert "no space left on the device" in result.text and "--resume" in result.text and str(out) in result.text
    assert "Traceback" not in result.text
    partial = read_run(out)
    assert not partial.complete and sum(len(t) for t in partial.arms.values()) == 2
    monkeypatch.setattr(RunWriter, "save_encoded", real)
    resumed = invoke("run", "-s", scen, "-o", out, "-j", "1", "--resume")
    assert resumed.exit_code == 0, resumed.text
    assert_same_datasets(h5_dump(study["run"])[0], h5_dump(out)[0])


def test_find_scenarios_on_a_full_device_says_so(tmp_path, study, monkeypatch):
    """A full device when the scenario file is written: exit code 1 and the file named; explicit scenarios are
    written whole or not at all, so the message says to run the command again (nothing to resume)."""
    import safeqp_cli.store

    def full(path, *args, **kwargs):
        raise _no_space(path)

    monkeypatch.setattr(safeqp_cli.store, "write_scenarios", full)  # the command imports it when it runs
    out = tmp_path / "scenarios.h5"
    result = invoke("find-scenarios", study["config"], "-o", out)
    assert result.exit_code == 1, result.text
    assert "no space left on the device" in result.text and "run the command again" in result.text
    assert "Traceback" not in result.text and not out.exists()


# ----------------------------------------------------------------------------- interruptions (real processes)


@pytest.fixture(scope="module")
def long_study(tmp_path_factory, write_config):
    """Five explicit scenarios of 1.6 s (about 1.5 s of work on one worker), and their uninterrupted run."""
    folder = tmp_path_factory.mktemp("long_study")
    a, b, c = QUICK_EXPLICIT
    explicit = [a, b, c, {**a, "obstacles": a["obstacles"] + b["obstacles"]}, {**a, "obstacles": []}]
    config = write_config(folder / "long.yaml", duration=1.6, explicit=explicit)
    scen, reference = folder / "scenarios.h5", folder / "reference.h5"
    assert invoke("find-scenarios", config, "-o", scen).exit_code == 0
    started = time.perf_counter()
    result = invoke("run", "-s", scen, "-o", reference, "-j", "1")
    assert result.exit_code == 0, result.text
    return dict(folder=folder, config=config, scenarios=scen, reference=reference,
                seconds=time.perf_counter() - started)


def test_run_killed_then_resumed_equals_an_uninterrupted_run(tmp_path, long_study, h5_dump, assert_same_datasets):
    (scen,) = [Path(shutil.copy(long_study["scenarios"], tmp_path / "scenarios.h5"))]
    out, parts = tmp_path / "run.h5", tmp_path / "run.h5.parts"
    proc = safeqp_process("run", "-s", scen, "-o", out, "-j", "1", cwd=tmp_path)
    # Checkpoint n + 1 is written after the index that lists checkpoint n: at two, the index holds one or two.
    wait_for(lambda: len(checkpoints(parts)) >= 2, proc, "the second checkpoint")
    if proc.poll() is not None:  # finished before it could be killed: then it must have finished well
        stdout, stderr = proc.communicate()
        assert proc.returncode == 0, stderr
        assert read_run(out).complete
        pytest.skip(f"the run ({long_study['seconds']:.1f} s of work) ended before the kill; nothing to resume")
    proc.kill()
    proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == -signal.SIGKILL

    # The run file is readable as it was at the kill: the scenarios finished so far, marked incomplete.
    saved = checkpoints(parts)
    reference, _ = h5_dump(long_study["reference"])
    with h5py.File(out) as f:
        assert not f.attrs["complete"] and f.attrs["kind"] == "safeqp-run"
        held = [f"{arm}/{name}.h5" for arm in ARMS for name in f[arm]]
        # The index is rewritten right after each checkpoint: a kill in between leaves it one behind.
        assert set(held) <= set(saved) and len(held) >= max(len(saved) - 1, 1)
        for entry in held:
            group = f[entry[:-3]]
            for name, ds in group.items():
                assert ds[()].tobytes() == reference[f"{entry[:-3]}/{name}"].tobytes(), (entry, name)
    partial = read_run(out)
    assert sum(len(t) for t in partial.arms.values()) == len(held)

    # Neither a plain rerun nor a rerun of the other arm touches what the killed run left.
    before = listing(tmp_path)
    assert_usage_error(invoke("run", "-s", scen, "-o", out, "-j", "1"), "checkpoints of an interrupted run")
    assert listing(tmp_path) == before

    result = invoke("run", "-s", scen, "-o", out, "-j", "1", "--resume")
    assert result.exit_code == 0, result.text
    assert read_run(out).complete and not parts.exists()
    assert_same_datasets(reference, h5_dump(out)[0])


@pytest.fixture(scope="module")
def long_search(tmp_path_factory, write_config):
    """A relaxed search for 16 scenarios on 2 s free motions (about half the tries pass, ~1 s of work)."""
    folder = tmp_path_factory.mktemp("long_search")
    config = write_config(folder / "search.yaml", duration=2.0, count=16, seed=3, success_tolerance=0.7,
                          success_velocity=1e3)
    reference = folder / "reference.h5"
    started = time.perf_counter()
    result = invoke("find-scenarios", config, "-o", reference, "-j", "1")
    assert result.exit_code == 0, result.text
    sset, _, _ = read_scenarios(reference)
    assert sset.tries > sset.accepted, "the relaxed success test should reject some tries"
    return dict(config=config, reference=reference, seconds=time.perf_counter() - started)


def test_search_killed_then_resumed_equals_an_uninterrupted_search(tmp_path, long_search, h5_dump,
                                                                   assert_same_datasets):
    out = tmp_path / "scenarios.h5"
    proc = safeqp_process("find-scenarios", long_search["config"], "-o", out, "-j", "1", cwd=tmp_path)
    wait_for(out.exists, proc, "the first search checkpoint")
    if proc.poll() is not None:
        stdout, stderr = proc.communicate()
        assert proc.returncode == 0, stderr
        pytest.skip(f"the search ({long_search['seconds']:.1f} s of work) ended before the kill; nothing to resume")
    proc.kill()
    proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == -signal.SIGKILL

    full, _, _ = read_scenarios(long_search["reference"])
    partial, _, _ = read_scenarios(out)  # a whole file: written by rename
    assert not partial.complete
    assert 1 <= partial.accepted < full.accepted and partial.accepted <= partial.tries < full.tries
    for got, want in zip(partial.scenarios, full.scenarios):  # the first accepted tries, in order
        assert got.q0.tobytes() == want.q0.tobytes() and got.obstacles.tobytes() == want.obstacles.tobytes()
    assert_usage_error(invoke("run", "-s", out, "-o", tmp_path / "run.h5"), "interrupted scenario search")

    result = invoke("find-scenarios", long_search["config"], "-o", out, "-j", "1", "--resume")
    assert result.exit_code == 0, result.text
    (d_full, a_full), (d_res, a_res) = h5_dump(long_search["reference"]), h5_dump(out)
    assert_same_datasets(d_full, d_res)
    for key in ("seed", "tries", "accepted", "content_sha256", "complete"):
        assert a_full["/"][key] == a_res["/"][key], key


def test_search_terminated_ends_cleanly(tmp_path, long_search):
    out = tmp_path / "scenarios.h5"
    proc = safeqp_process("find-scenarios", long_search["config"], "-o", out, "-j", "1", cwd=tmp_path)
    wait_for(out.exists, proc, "the first search checkpoint")
    if proc.poll() is not None:
        proc.communicate()
        pytest.skip(f"the search ({long_search['seconds']:.1f} s of work) ended before the signal")
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr and "Traceback" not in stderr
    partial, _, _ = read_scenarios(out)
    full, _, _ = read_scenarios(long_search["reference"])
    assert not partial.complete and 1 <= partial.accepted < full.accepted
    # Written on the interruption: the tries made up to the signal, not only up to the last acceptance.
    assert partial.tries >= partial.accepted


def _group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_run_terminated_ends_cleanly(tmp_path, long_study, write_config, how):
    """SIGTERM to the command, or Ctrl-C (SIGINT to its whole process group, workers included), on 2 workers:
    exit code 130, a readable incomplete run file, no traceback from the command or its workers, no worker left."""
    (scen,) = [Path(shutil.copy(long_study["scenarios"], tmp_path / "scenarios.h5"))]
    longer = write_config(tmp_path / "longer.yaml", duration=8.0)  # plenty left to do at the signal
    out, parts = tmp_path / "run.h5", tmp_path / "run.h5.parts"
    proc = safeqp_process("run", "-s", scen, "-c", longer, "-o", out, "-j", "2", cwd=tmp_path, new_session=True)
    wait_for(lambda: len(checkpoints(parts)) >= 1, proc, "the first checkpoint")
    assert proc.poll() is None, proc.communicate()
    if how == "sigterm":
        proc.send_signal(signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    deadline = time.monotonic() + 10
    while not _group_gone(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _group_gone(proc.pid), "a worker process outlived the command"
    run = read_run(out)
    assert not run.complete
    # On a clean interruption the index is brought up to date: it lists every checkpoint.
    with h5py.File(out) as f:
        assert sorted(f"{arm}/{name}.h5" for arm in ARMS for name in f[arm]) == checkpoints(parts)
    assert 1 <= sum(len(t) for t in run.arms.values()) == len(checkpoints(parts)) < 10
    assert all(t.samples == 4001 and t.status == "completed" for traces in run.arms.values() for t in traces)


# ----------------------------------------------------------------------------- QP failures


class SolverPanic(BaseException):
    """Stands for Clarabel's PanicException, which derives from BaseException."""


QP_FAILURES = {
    "raises": QPStatus.SOLVER_ERROR,
    "max-iterations": QPStatus.MAX_ITERATIONS,
    "infeasible": QPStatus.INFEASIBLE,
    "nan-solution": QPStatus.NUMERICAL_ERROR,
}


@pytest.fixture
def binding_study(tmp_path, write_config, wire_scenarios):
    """The small study under tight impact-energy limits, so that the QP solver is called at some samples."""
    cfg = write_config(tmp_path / "tight.yaml", explicit=wire_scenarios,
                       sections={"limits": {"energy_safe": 0.1, "energy_slope": 1.0}})
    scen = tmp_path / "scenarios.h5"
    assert invoke("find-scenarios", cfg, "-o", scen).exit_code == 0
    return cfg, scen


@pytest.mark.parametrize("failure", list(QP_FAILURES))
def test_qp_failure_uses_the_fallback_torque_and_is_reported(tmp_path, binding_study, monkeypatch, robot, failure):
    _, scen = binding_study
    calls = []

    def failing(self, program, a, b):
        calls.append(len(b))
        if failure == "raises":
            raise SolverPanic("injected solver panic")
        n = len(program.f)
        if failure == "nan-solution":  # "solved", but not a usable solution
            return np.full(n, np.nan), QPStatus.SOLVED
        return np.zeros(n), QP_FAILURES[failure]

    monkeypatch.setattr(qp._ClarabelWorkspace, "solve", failing)
    out = tmp_path / "run.h5"
    result = invoke("run", "-s", scen, "-o", out, "-j", "1")
    assert result.exit_code == 0, result.text
    run = read_run(out)
    assert run.complete
    code = QP_FAILURES[failure]
    failed = {arm: [np.flatnonzero(t.qp_status == code) for t in traces] for arm, traces in run.arms.items()}
    assert sum(len(k) for k in failed["with"]) == len(calls) > 0  # one failed sample per solver call
    assert sum(len(k) for k in failed["without"]) == 0  # no rows, no solver
    ctrl, limit = run.config.controller, robot.torque_limit
    data = robot.create_data()
    for trace, samples in zip(run.arms["with"], failed["with"]):
        assert trace.status == "completed"
        assert set(np.unique(trace.qp_status)) <= {QPStatus.SOLVED, code}
        for k in samples:  # the safe-stop torque g - B dq, clipped, was applied
            state = compute_state(robot, data, trace.q[k], trace.dq[k])
            expected = np.clip(state.gravity - ctrl.damping * trace.dq[k], -limit, limit)
            assert trace.tau_qp[k].tobytes() == fallback_torque(state, ctrl, limit).tobytes() == expected.tobytes()
            assert trace.tau[k].tobytes() == np.clip(trace.tau_qp[k], -limit, limit).tobytes()
            assert np.all(np.isfinite(trace.tau[k]))

    monkeypatch.setattr(safeqp_cli.analysis, "make_figures", lambda arms, config, folder: [])  # tables only
    result = invoke("analyze", out, "-o", tmp_path / "analysis")
    assert result.exit_code == 0, result.text
    tables = json.loads((tmp_path / "analysis" / "tables.json").read_text())
    assert tables["qp"]["with"]["fallback_samples"] == len(calls)
    assert tables["qp"]["with"]["status_samples"][code.name] == len(calls)
    assert tables["qp"]["without"]["fallback_samples"] == 0
    assert tables["summary"]["with"]["fallback_samples"] == len(calls)
    assert f"fallback torque at {len(calls)} samples" in result.text
    assert f"fallback torque at {len(calls)} samples" in (tmp_path / "analysis" / "tables.md").read_text()


# ----------------------------------------------------------------------------- divergence

DIVERGENCE = {
    # A speed cap between the moving scenario's joint speeds (~1.4 rad/s) and the resting one's (~0.02).
    "speed-cap": ({"simulation": {"max_joint_velocity": 0.5}}, ["diverged", "completed"],
                  "exceeds simulation.max_joint_velocity (0.5 rad/s)"),
    # A huge spring with no torque or speed cap: the explicit step blows up to inf/NaN.
    "non-finite": ({"controller": {"stiffness": 1e12}, "robot": {"torque_limit": 1e300},
                    "simulation": {"max_joint_velocity": 1e300}}, ["diverged", "diverged"], "non-finite state"),
}


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the blow-up itself
@pytest.mark.parametrize("variant", list(DIVERGENCE))
def test_divergence_ends_the_scenario_not_the_batch(tmp_path, write_config, robot, variant):
    sections, statuses, message = DIVERGENCE[variant]
    a = QUICK_EXPLICIT[0]
    at_rest = [float(x) for x in end_effector_position(robot, robot.create_data(), np.array(a["q0"]))]
    explicit = [a, {**a, "goal": at_rest}]  # moving, then one whose goal is its start
    cfg = write_config(tmp_path / "diverge.yaml", explicit=explicit, sections=sections)
    scen, out = tmp_path / "scenarios.h5", tmp_path / "run.h5"
    assert invoke("find-scenarios", cfg, "-o", scen).exit_code == 0
    result = invoke("run", "-s", scen, "-o", out, "-j", "1")
    assert result.exit_code == 0, result.text
    run = read_run(out)
    assert run.complete
    diverged = []
    for arm in ARMS:
        assert [t.status for t in run.arms[arm]] == statuses
        for i, trace in enumerate(run.arms[arm]):
            if trace.status != "diverged":
                assert np.all(np.isfinite(trace.q)) and trace.message == ""
                continue
            diverged.append((arm, i))
            assert message in trace.message and not trace.goal_reached
            last = int(np.flatnonzero(trace.qp_status != QPStatus.NO_QP)[-1])  # the last sample simulated
            assert last < trace.samples - 1
            assert np.all(np.isnan(trace.q[last + 1:])) and np.all(trace.qp_status[last + 1:] == QPStatus.NO_QP)
            assert np.all(np.isfinite(trace.q[: last + 1]))
        with h5py.File(out) as f:
            assert [f[arm][f"s{i:03d}"].attrs["status"] for i in range(2)] == statuses

    analysis = tmp_path / "analysis"
    result = invoke("analyze", out, "-o", analysis)  # with the figures: NaN-tailed traces must not break them
    assert result.exit_code == 0, result.text
    tables = json.loads((analysis / "tables.json").read_text())
    md = (analysis / "tables.md").read_text()
    for arm in ARMS:
        indices = [i for a_, i in diverged if a_ == arm]
        assert tables["summary"][arm]["diverged"] == len(indices)
        assert [d["scenario"] for d in tables["qp"][arm]["diverged"]] == indices
        assert all(message in d["message"] for d in tables["qp"][arm]["diverged"])
    assert "scenario 0 diverged: " in md and message in md
    assert f"diverged {statuses.count('diverged')}" in result.text
    assert len(list(analysis.glob("*.png"))) == 11


# ----------------------------------------------------------------------------- reproducibility and provenance


def test_one_and_two_workers_give_identical_run_files(tmp_path, study, h5_dump, assert_same_datasets):
    (scen,) = _copy(study, tmp_path, "scenarios")
    result = invoke("run", "-s", scen, "-o", tmp_path / "two.h5", "-j", "2")
    assert result.exit_code == 0, result.text
    one, two = h5_dump(study["run"]), h5_dump(tmp_path / "two.h5")
    assert_same_datasets(one[0], two[0])
    for name in one[1]:
        if name != "/":
            assert one[1][name].keys() == two[1][name].keys(), name
            for key, value in one[1][name].items():
                if key not in TIMING_ATTRS:  # the wall time of a step differs from run to run
                    assert np.array_equal(value, two[1][name][key]), (name, key)


def _git(*args) -> str:
    root = Path(safeqp_cli.__file__).resolve().parent.parent
    done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else "unknown"


@pytest.fixture
def result_files(tmp_path, study, write_config, monkeypatch):
    """{what: (path, config file)} for each kind of result file: scenarios, run, an interrupted run's index,
    a search checkpoint, a searched scenarios file."""
    files = {"scenarios": (study["scenarios"], study["config"]), "run": (study["run"], study["config"])}
    real_arms = safeqp_cli.study.run_arms

    def interrupted(*args, on_done, **kwargs):
        def done(*a):
            on_done(*a)
            raise KeyboardInterrupt

        return real_arms(*args, on_done=done, **kwargs)

    monkeypatch.setattr(safeqp_cli.study, "run_arms", interrupted)
    assert invoke("run", "-s", study["scenarios"], "-o", tmp_path / "index.h5", "-j", "1").exit_code == 130
    files["interrupted run"] = (tmp_path / "index.h5", study["config"])
    search = write_config(tmp_path / "search.yaml", duration=0.1, count=2, seed=13, success_tolerance=100.0)
    with pytest.MonkeyPatch.context() as patch:
        interrupt_search_at(patch, 1)
        assert invoke("find-scenarios", search, "-o", tmp_path / "checkpoint.h5", "-j", "1").exit_code == 130
    files["search checkpoint"] = (tmp_path / "checkpoint.h5", search)
    assert invoke("find-scenarios", search, "-o", tmp_path / "searched.h5", "-j", "1").exit_code == 0
    files["searched scenarios"] = (tmp_path / "searched.h5", search)
    return files


def test_every_result_file_records_its_provenance(result_files):
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    dirty = "unknown" if commit == "unknown" else ("true" if status else "false")
    versions = {"safeqp_version": "safeqp", "pinocchio_version": "pin", "clarabel_version": "clarabel",
                "numpy_version": "numpy", "h5py_version": "h5py"}
    for what, (path, cfg) in result_files.items():
        config = load_config(cfg)
        with h5py.File(path) as f:
            attrs = dict(f.attrs)
            text = f["config"][()].decode()
        for key, package in versions.items():
            assert attrs[key] == importlib.metadata.version(package), (what, key)
        assert attrs["numpy_version"] == np.__version__ and attrs["h5py_version"] == h5py.__version__
        assert attrs["git_commit"] == commit and attrs["git_dirty"] == dirty, what
        assert dt.datetime.fromisoformat(attrs["created"]).tzinfo is not None, what
        assert int(attrs["seed"]) == config.scenarios.seed, what
        assert text == config.to_yaml(), what  # the resolved config: every key, the URDF as an absolute path
        assert f"urdf: {DEFAULT_URDF}" in text
        assert "complete" in attrs and bool(attrs["complete"]) == (what not in ("interrupted run", "search checkpoint"))


def test_success_test_longer_than_the_run_is_refused(tmp_path, write_config):
    """A search whose success test needs more samples than the run has is refused at once (it could
    never accept a try), naming the key and the file; nothing is written."""
    cfg = write_config(tmp_path / "short.yaml", duration=0.01, count=1)
    out = tmp_path / "s.h5"
    assert_usage_error(invoke("find-scenarios", cfg, "--out", out), "scenarios.success_samples", "short.yaml")
    assert not out.exists()


def test_duration_must_be_whole_steps(tmp_path, write_config):
    """A duration that is not a whole number of steps is an error, not a silent rounding."""
    cfg = write_config(tmp_path / "odd.yaml", duration=0.0105, count=1)
    assert_usage_error(invoke("find-scenarios", cfg, "--out", tmp_path / "s.h5"), "simulation.duration", "whole number")


def test_overwrite_of_one_arm_keeps_the_other_partial_arm(tmp_path, write_config, wire_scenarios, h5_dump):
    """`run --with-constraints --overwrite` next to an interrupted `--without-constraints` arm keeps that
    arm's finished scenarios (they live in the checkpoints the overwrite discards)."""
    from safeqp_cli.config import load_config
    from safeqp_cli.scenarios import explicit_scenarios
    from safeqp_cli.store import RunWriter, read_run, write_scenarios

    config = load_config(write_config(tmp_path / "c.yaml", explicit=wire_scenarios))
    sset = explicit_scenarios(config)
    digest = write_scenarios(tmp_path / "s.h5", sset, config)
    out = tmp_path / "run.h5"
    first = RunWriter(out, sset, digest, config, ("without",))
    first.open()
    from safeqp_cli import simulate

    trace = simulate(config, sset.scenarios[0], False)
    first.save("without", 0, trace)  # then the run is killed: out is an index into the checkpoints
    second = RunWriter(out, sset, digest, config, ("with",))
    second.open(overwrite=True)
    second.save("with", 0, simulate(config, sset.scenarios[0], True))
    assert second.finish() is False  # the kept arm is partial
    run = read_run(out)
    assert run.indices["without"] == [0]
    assert run.arms["without"][0].arrays["q"].tobytes() == trace.arrays["q"].tobytes()


def test_interrupt_dropped_in_a_finalizer_is_raised_at_the_next_check(monkeypatch):
    """A SIGTERM whose KeyboardInterrupt lands in a finalizer (where Python drops it) is neither printed
    nor lost: the command's next check between tries or scenarios raises it."""
    reported = []
    monkeypatch.setattr(sys, "unraisablehook", reported.append)  # what would print "Exception ignored"

    class SignalledWhileFinalized:
        def __del__(self):
            signal.raise_signal(signal.SIGTERM)
            # The handler runs at the next bytecode, still inside this finalizer.
            self.handled = True

    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    with interruptible() as check:
        SignalledWhileFinalized()
        with pytest.raises(KeyboardInterrupt):
            check()
    assert reported == []
    assert {sig: signal.getsignal(sig) for sig in handlers} == handlers and sys.unraisablehook == reported.append


def test_an_interrupted_analysis_leaves_no_output_and_runs_again_without_overwrite(tmp_path, study, monkeypatch):
    """Ctrl-C while analyze draws its figures: none of its files is left in --out (they are written in a
    hidden folder and moved in when all are done), so the same command then runs without --overwrite."""
    real = safeqp_cli.analysis.make_figures

    def interrupted(arms, config, folder):
        real(arms, config, folder)
        raise KeyboardInterrupt

    out = tmp_path / "analysis"
    with monkeypatch.context() as patch:
        patch.setattr(safeqp_cli.analysis, "make_figures", interrupted)
        assert invoke("analyze", study["run"], "-o", out).exit_code == 130
    assert list(out.iterdir()) == []
    result = invoke("analyze", study["run"], "-o", out)
    assert result.exit_code == 0, result.text
    assert {"tables.json", "tables.md", "fig05a.png"} <= {p.name for p in out.iterdir()}
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_an_interrupted_animation_leaves_no_file_cut_short(tmp_path, study, monkeypatch):
    """Ctrl-C after two frames of show's GIF (whose writer saves the frames it has on the way out): the GIF is
    not left under its name, the dashboard written before it is, and show then writes the GIF with --overwrite."""
    import safeqp_cli.show

    real = safeqp_cli.show.write_animation

    def interrupted(*args, on_frame=None, **kwargs):
        def frame(done, total):
            if done == 2:
                raise KeyboardInterrupt

        return real(*args, on_frame=frame, **kwargs)

    out = tmp_path / "show"
    with monkeypatch.context() as patch:
        patch.setattr(safeqp_cli.show, "write_animation", interrupted)
        assert invoke("show", study["run"], "--scenario", 0, "--fps", 10, "-o", out).exit_code == 130
    assert sorted(p.name for p in out.iterdir()) == ["scenario-000-dashboard.png"]
    result = invoke("show", study["run"], "--scenario", 0, "--fps", 10, "-o", out, "--overwrite")
    assert result.exit_code == 0, result.text
    assert sorted(p.name for p in out.iterdir()) == ["scenario-000-dashboard.png", "scenario-000.gif"]


def test_sigterm_while_outputs_are_written_leaves_none_of_them(tmp_path):
    """SIGTERM (timeout, kill, a batch system) inside a command's staged outputs ends like Ctrl-C: the hidden
    folder and what was written in it are removed."""
    from safeqp_cli.cli.common import _staged

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        with _staged(out) as stage:
            (stage / "tables.json").write_text("{}")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises here
    assert list(out.iterdir()) == []
