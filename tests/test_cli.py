"""The ``safeqp`` command line through typer's CliRunner: every command and option, and the file layout.

One small explicit study (3 scenarios with 1, 2 and 0 obstacles placed on the free motion, 0.3 s)
goes through find-scenarios -> run -> analyze once for the module; the other tests copy its files.
"""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import json
import re
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest
import typer

import safeqp_cli.study
from safeqp_cli import cli
from safeqp_cli.analysis import FIGURE_NAMES
from safeqp_cli.cli import app

from cli_helpers import assert_usage_error, interrupt_search_at, invoke
from safeqp_cli.config import Config, config_from_text, load_config, with_scenarios_of
from safeqp_cli.scenarios import Scenario, ScenarioSet
from safeqp_cli.simulation import simulate
from safeqp_cli.store import read_run, read_scenarios, stored_urdf, write_scenarios
from safeqp_cli.trace import FIELD_NAMES, FIELD_UNITS, TRACE_FIELDS

ARMS = ("without", "with")
N_LINKS = 6
FIGURES = ["fig05a.png", "fig05b.png", "fig06.png", "fig07.png", "fig08.png", "fig09.png", "fig10.png",
           "fig11.png", "fig12.png", "fig13.png", "fig14.png"]
TABLE1_KEYS = {"samples", "positive_error_pct", "mean_positive_error", "std_positive_error"}
TABLE2_KEYS = {"scenarios_with_contact", "contact_seconds"} | TABLE1_KEYS
#: Seed written into the study's config (not the default 0, so that the stored seed can be told apart).
STUDY_SEED = 5
#: Relative tolerance of contact seconds recomputed from the run file (a sum of dt's).
SECONDS_RTOL = 1e-12




@pytest.fixture(scope="module")
def study(tmp_path_factory, write_config, wire_scenarios):
    """explicit scenarios -> find-scenarios -> run (both arms, 2 workers) -> analyze, once."""
    folder = tmp_path_factory.mktemp("cli_study")
    config = write_config(folder / "study.yaml", explicit=wire_scenarios, seed=STUDY_SEED)
    scen, run, analysis = folder / "scenarios.h5", folder / "run.h5", folder / "analysis"
    started = dt.datetime.now(dt.timezone.utc).replace(microsecond=0)
    results = {
        "find_result": invoke("find-scenarios", config, "--out", scen),
        "run_result": invoke("run", "--scenarios", scen, "--out", run, "--workers", "2"),
        "analyze_result": invoke("analyze", run, "--out", analysis),
    }
    for name, result in results.items():
        assert result.exit_code == 0, (name, result.text)
    return dict(folder=folder, config=config, scenarios=scen, run=run, analysis=analysis,
                explicit=wire_scenarios, started=started, **results)


def _bytes(path):
    return path.read_bytes()


def _copy(study, tmp_path, *names: str):
    return [shutil.copy(study[name], tmp_path / study[name].name) for name in names]


# ----------------------------------------------------------------------------- help


def _commands():
    return typer.main.get_command(app).commands


def test_main_help_lists_every_command():
    result = invoke("--help")
    assert result.exit_code == 0
    assert "Usage: safeqp" in result.text and "--help" in result.text
    assert {"find-scenarios", "run", "analyze"} <= set(_commands())
    for name, command in _commands().items():
        assert re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", result.text), name
        assert command.help.split("\n")[0][:40] in result.text


#: Options whose default is decided at run time: the help says what it is.
DOCUMENTED_DEFAULTS = {
    ("find-scenarios", "workers"): "[default: the machine's cores]",
    ("run", "workers"): "[default: the machine's cores]",
    ("run", "with_constraints"): "[default: both arms]",
    ("bench", "config_path"): "[default: the paper's setup]",
    ("show", "config_path"): "[default: the run's config]",
}
EXPECTED_DEFAULTS = {
    "find-scenarios": ["[default: results/scenarios.h5]"],
    "run": ["[default: results/scenarios.h5]", "[default: results/run.h5]"],
    "analyze": ["[default: results/analysis]"],
    "compare": ["[default: results/compare]", "[default: with]", "[default: 1000]"],
    "pool": ["[default: results/pool]"],
    "show": ["[default: both]", "[default: results/show]", "[default: 1.0]", "[default: 20]", "[default: gif]"],
}


@pytest.mark.parametrize("name", sorted(_commands()))
def test_command_help_lists_every_option_with_its_default(name):
    result = invoke(name, "--help")
    assert result.exit_code == 0, result.text
    text = result.text
    assert f"Usage: safeqp {name}" in text
    for param in _commands()[name].params:
        if isinstance(param, typer.core.TyperArgument):
            assert param.metavar in text
            continue
        for opt in param.opts + param.secondary_opts:
            assert re.search(rf"(?<![\w-]){re.escape(opt)}(?![\w-])", text), opt
        if (name, param.name) in DOCUMENTED_DEFAULTS:
            assert DOCUMENTED_DEFAULTS[name, param.name] in text, param.name
        elif param.default is True and param.secondary_opts:  # --x/--no-x: the help names the side
            assert f"[default: {param.opts[0].lstrip('-')}]" in text, param.name
        elif param.default not in (None, False):
            assert f"[default: {param.default}]" in text, param.name
    for default in EXPECTED_DEFAULTS.get(name, []):
        assert default in text
    assert "--help" in text


def test_workers_must_be_positive(tmp_path, study):
    result = invoke("find-scenarios", study["config"], "--out", tmp_path / "s.h5", "--workers", "0")
    assert result.exit_code == 2 and not (tmp_path / "s.h5").exists()


# ----------------------------------------------------------------------------- find-scenarios


def test_find_scenarios_stores_explicit_scenarios(study):
    assert "3 explicit scenarios stored in" in study["find_result"].text
    sset, config, digest = read_scenarios(study["scenarios"])
    assert config == load_config(study["config"])
    assert (sset.seed, sset.tries, sset.accepted) == (STUDY_SEED, 3, 3)
    with h5py.File(study["scenarios"]) as f:
        assert (f.attrs["seed"], f.attrs["tries"], f.attrs["accepted"]) == (STUDY_SEED, 3, 3)
        assert f.attrs["content_sha256"] == digest
        obstacles = f["scenarios/obstacles"][()]
    assert obstacles.shape == (3, 2, 3)
    for i, given in enumerate(study["explicit"]):
        got = sset.scenarios[i]
        assert got.q0.tolist() == given["q0"] and got.goal.tolist() == given["goal"]
        assert got.obstacles.tolist() == given["obstacles"]
        assert np.isnan(obstacles[i, len(given["obstacles"]):]).all()


def test_find_scenarios_seed_override_explicit(tmp_path, study):
    out = tmp_path / "s.h5"
    result = invoke("find-scenarios", study["config"], "-o", out, "--seed", "11")
    assert result.exit_code == 0, result.text
    with h5py.File(out) as f:
        assert f.attrs["seed"] == 11
        stored = config_from_text(f["config"][()].decode())
        assert f.attrs["accepted"] == 3  # explicit scenarios are stored as given
    assert stored.scenarios.seed == 11


def test_find_scenarios_count_with_explicit_scenarios_is_an_error(tmp_path, study):
    """Every explicit scenario is stored: a --count that would be silently ignored is refused."""
    out = tmp_path / "s.h5"
    result = invoke("find-scenarios", study["config"], "-o", out, "--seed", "11", "--count", "4")
    assert_usage_error(result, str(study["config"]), "--count", "scenarios.explicit")
    assert not out.exists()


def test_find_scenarios_search_seed_and_count_overrides(tmp_path, write_config):
    # A success test that every try passes, on 0.2 s simulations: a cheap search.
    cfg = write_config(tmp_path / "search.yaml", duration=0.2, count=5, seed=1, success_tolerance=100.0,
                       success_velocity=1e3)
    out = tmp_path / "s.h5"
    result = invoke("find-scenarios", cfg, "--out", out, "--seed", "42", "--count", "2", "-j", "1")
    assert result.exit_code == 0, result.text
    assert "2 scenarios from 2 tries" in result.text
    # 0.2 s ends before the spring end reaches the goal (T* = 2.5 s): only this loose test passes, and it says so.
    assert "before the spring end reaches the goal" in " ".join(result.text.split())
    with h5py.File(out) as f:
        assert (f.attrs["seed"], f.attrs["tries"], f.attrs["accepted"]) == (42, 2, 2)
        stored = config_from_text(f["config"][()].decode())
        assert f["scenarios/contact_link"].shape == (2,)
    assert (stored.scenarios.seed, stored.scenarios.count) == (42, 2)


def test_find_scenarios_refuses_an_existing_out(tmp_path, study):
    out = tmp_path / "s.h5"
    assert invoke("find-scenarios", study["config"], "--out", out).exit_code == 0
    before = _bytes(out)
    result = invoke("find-scenarios", study["config"], "--out", out, "--seed", "9")
    assert_usage_error(result, "--overwrite", str(out))
    assert _bytes(out) == before
    result = invoke("find-scenarios", study["config"], "--out", out, "--seed", "9", "--overwrite")
    assert result.exit_code == 0, result.text
    with h5py.File(out) as f:
        assert f.attrs["seed"] == 9


def test_find_scenarios_missing_config(tmp_path):
    missing = tmp_path / "no-such-config.yaml"
    result = invoke("find-scenarios", missing, "--out", tmp_path / "s.h5")
    assert_usage_error(result, str(missing), "cannot read config file")
    assert not (tmp_path / "s.h5").exists()


def test_find_scenarios_bad_yaml(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("simulation:\n  duration: [0.3\n")
    result = invoke("find-scenarios", cfg, "--out", tmp_path / "s.h5")
    assert_usage_error(result, str(cfg), "not valid YAML")
    assert not (tmp_path / "s.h5").exists()


def test_find_scenarios_unknown_key(tmp_path):
    cfg = tmp_path / "typo.yaml"
    cfg.write_text("simulation:\n  durration: 0.3\n")
    assert_usage_error(invoke("find-scenarios", cfg, "--out", tmp_path / "s.h5"), "simulation.durration")


def test_find_scenarios_explicit_q0_of_the_wrong_size(tmp_path, write_config, wire_scenarios):
    short = {**wire_scenarios[0], "q0": wire_scenarios[0]["q0"][:5]}
    cfg = write_config(tmp_path / "five.yaml", explicit=[wire_scenarios[1], short])
    result = invoke("find-scenarios", cfg, "--out", tmp_path / "s.h5")
    assert_usage_error(result, "scenarios.explicit.1.q0 has 5 values", "6 joints")
    assert not (tmp_path / "s.h5").exists()


def test_find_scenarios_gives_up_after_max_tries(tmp_path, write_config):
    cfg = write_config(tmp_path / "hopeless.yaml", duration=0.2, count=1, max_tries=2, success_tolerance=1e-6)
    result = invoke("find-scenarios", cfg, "--out", tmp_path / "s.h5", "-j", "1")
    assert_usage_error(result, "scenarios.max_tries = 2")
    assert not (tmp_path / "s.h5").exists()


# ----------------------------------------------------------------------------- run: the file layout


def test_run_file_root_attributes(study):
    with h5py.File(study["run"]) as f, h5py.File(study["scenarios"]) as s:
        attrs = dict(f.attrs)
        scen_digest = s.attrs["content_sha256"]
    assert attrs["kind"] == "safeqp-run"
    assert attrs["safeqp_version"] == importlib.metadata.version("safeqp")
    in_git = subprocess.run(["git", "-C", str(Path(safeqp_cli.__file__).parent), "rev-parse", "HEAD"],
                            capture_output=True).returncode == 0
    assert re.fullmatch(r"[0-9a-f]{40}" if in_git else "unknown", attrs["git_commit"]), attrs["git_commit"]
    created = dt.datetime.fromisoformat(attrs["created"])
    assert created.tzinfo is not None
    assert study["started"] <= created <= dt.datetime.now(dt.timezone.utc)
    assert (attrs["seed"], attrs["tries"], attrs["accepted"]) == (STUDY_SEED, 3, 3)
    assert attrs["scenarios_sha256"] == scen_digest == read_scenarios(study["scenarios"])[2]
    assert bool(attrs["complete"])
    assert not study["run"].with_name("run.h5.parts").exists()


def test_scenarios_and_run_files_hold_the_robots_urdf_text(study):
    """The URDF text the robot was built from, as read, in both files: the robot a run was simulated with is
    known from the file alone, whatever becomes of the path in its config."""
    text = Path(load_config(study["config"]).robot.urdf).read_text()
    assert stored_urdf(study["scenarios"]) == read_run(study["run"]).robot_urdf == text


def test_run_notes_scenarios_found_with_another_urdf(tmp_path, study, write_config):
    (scen,) = _copy(study, tmp_path, "scenarios")
    with h5py.File(scen, "r+") as f:
        edited = f["robot_urdf"][()].decode().replace("<robot", "<!-- edited since -->\n<robot", 1)
        del f["robot_urdf"]
        f.create_dataset("robot_urdf", data=edited)
    short = write_config(tmp_path / "short.yaml", duration=0.02)
    result = invoke("run", "-s", scen, "-c", short, "-o", tmp_path / "run.h5", "--without-constraints", "-j", "1")
    assert result.exit_code == 0, result.text
    assert "found with another URDF text" in " ".join(result.text.split())
    # The run holds the URDF it was simulated with, not the search's.
    assert read_run(tmp_path / "run.h5").robot_urdf == Path(load_config(short).robot.urdf).read_text() != edited


def test_run_file_config_is_the_yaml_text(study):
    with h5py.File(study["run"]) as f:
        text = f["config"][()].decode()
    assert config_from_text(text) == load_config(study["config"])
    assert text == load_config(study["config"]).to_yaml()


def _shape(spec: str, samples: int, n_obstacles: int) -> tuple[int, ...]:
    return {"(S,)": (samples,), "(S, n)": (samples, 6), "(S, 3)": (samples, 3), "(S, K)": (samples, n_obstacles),
            "(S, K, L)": (samples, n_obstacles, N_LINKS)}[spec]


def test_run_file_arms_hold_every_trace_field(study):
    config = load_config(study["config"])
    samples = int(round(config.simulation.duration / config.simulation.dt)) + 1
    assert samples == 151
    with h5py.File(study["run"]) as f:
        assert {"with", "without", "config", "scenarios"} <= set(f)
        for arm in ARMS:
            assert sorted(f[arm]) == ["s000", "s001", "s002"]
            for i, given in enumerate(study["explicit"]):
                g = f[arm][f"s{i:03d}"]
                assert sorted(g) == sorted(FIELD_NAMES)
                for spec in TRACE_FIELDS:
                    ds = g[spec.name]
                    assert ds.shape == _shape(spec.shape, samples, len(given["obstacles"])), (arm, i, spec.name)
                    assert ds.attrs["unit"] == FIELD_UNITS[spec.name]
                assert isinstance(g.attrs["goal_reached"], (bool, np.bool_))
                assert g.attrs["status"] == "completed" and g.attrs["message"] == ""


def test_run_file_traces_are_the_simulated_arms(study, robot):
    """Each arm holds the simulation of its own scenario with its own constraint flag."""
    run = read_run(study["run"])
    for arm, flag in (("without", False), ("with", True)):
        for scenario, stored in zip(run.scenarios.scenarios, run.arms[arm], strict=True):
            fresh = simulate(run.config, scenario, with_constraints=flag, robot=robot)
            for name in FIELD_NAMES:
                assert stored.arrays[name].tobytes() == fresh.arrays[name].tobytes(), (arm, name)
            assert stored.goal_reached == fresh.goal_reached
    assert not any(t.qp_rows.any() for t in run.arms["without"])
    assert run.arms["with"][0].qp_rows.any()


# ----------------------------------------------------------------------------- run: arms, refusals, overrides


def test_run_one_arm_then_the_other(tmp_path, study, h5_dump, assert_same_datasets):
    (scen,) = _copy(study, tmp_path, "scenarios")
    out = tmp_path / "run.h5"
    result = invoke("run", "-s", scen, "-o", out, "--with-constraints", "-j", "1")
    assert result.exit_code == 0, result.text
    assert "3 scenarios x 1 arm(s)" in result.text
    with h5py.File(out) as f:
        assert "with" in f and "without" not in f
    first, _ = h5_dump(out)

    result = invoke("run", "-s", scen, "-o", out, "--without-constraints", "-j", "1")
    assert result.exit_code == 0, result.text
    both, _ = h5_dump(out)
    assert_same_datasets({k: v for k, v in first.items() if k.startswith("with/")},
                         {k: v for k, v in both.items() if k.startswith("with/")})
    # Together they are the two-arm run of the same scenarios and config.
    full, _ = h5_dump(study["run"])
    assert_same_datasets(full, both)
    assert read_run(out).complete
    # Both flags at once name no one arm: refused, rather than the last one winning.
    assert_usage_error(invoke("run", "-s", scen, "-o", tmp_path / "two.h5", "--with-constraints",
                              "--without-constraints"), "give one of them, or neither for both arms")
    assert not (tmp_path / "two.h5").exists()


def test_run_refuses_an_arm_already_present(tmp_path, study):
    scen, run = _copy(study, tmp_path, "scenarios", "run")
    before = _bytes(run)
    for flag in ("--with-constraints", "--without-constraints", None):
        args = ["run", "-s", scen, "-o", run, "-j", "1"] + ([flag] if flag else [])
        assert_usage_error(invoke(*args), "already holds the arm", "--overwrite")
        assert _bytes(run) == before
    result = invoke("run", "-s", scen, "-o", run, "--with-constraints", "-j", "1", "--overwrite")
    assert result.exit_code == 0, result.text
    assert "with" in read_run(run).arms


def test_run_refuses_a_run_file_of_other_scenarios(tmp_path, study):
    scen, run = _copy(study, tmp_path, "scenarios", "run")
    other = tmp_path / "other.h5"
    assert invoke("find-scenarios", study["config"], "-o", other, "--seed", "6").exit_code == 0
    before = _bytes(run)
    result = invoke("run", "-s", other, "-o", run, "--without-constraints", "-j", "1")
    assert_usage_error(result, str(run), "other scenarios", "--overwrite")
    assert _bytes(run) == before
    # The same config (an override) with other scenarios is refused too.
    override = study["config"]
    assert invoke("run", "-s", scen, "-c", override, "-o", tmp_path / "r2.h5", "--with-constraints",
                  "-j", "1").exit_code == 0
    before = _bytes(tmp_path / "r2.h5")
    result = invoke("run", "-s", other, "-c", override, "-o", tmp_path / "r2.h5", "--without-constraints", "-j", "1")
    assert_usage_error(result, "other scenarios")
    assert _bytes(tmp_path / "r2.h5") == before


def test_run_notes_a_walk_that_ends_before_a_longer_run(tmp_path, write_config, wire_scenarios):
    """A path stored up to the scenarios' duration is cut there: a longer run says that the human then stands."""
    walking = [{**wire_scenarios[0], "velocities": [[0.0, 0.1, 0.0]]}, wire_scenarios[2]]
    config = write_config(tmp_path / "walk.yaml", explicit=walking)
    scen, drawn = tmp_path / "scenarios.h5", load_config(config).simulation.duration
    assert invoke("find-scenarios", config, "--out", scen).exit_code == 0
    longer = write_config(tmp_path / "longer.yaml", duration=2 * drawn, explicit=walking)
    result = invoke("run", "-s", scen, "-c", longer, "--without-constraints", "-o", tmp_path / "longer.h5")
    assert result.exit_code == 0, result.text
    text = " ".join(result.text.split())
    assert f"walks up to t = {drawn:g} s in 1 of 2 scenarios" in text and f"lasts {2 * drawn:g} s" in text
    same = invoke("run", "-s", scen, "--without-constraints", "-o", tmp_path / "same.h5")
    assert same.exit_code == 0 and "walks up to" not in same.text


def test_run_missing_scenarios_file(tmp_path):
    missing = tmp_path / "none.h5"
    assert_usage_error(invoke("run", "-s", missing, "-o", tmp_path / "run.h5"), str(missing), "file not found",
                       f"'safeqp find-scenarios CONFIG --out {missing}'", "--scenarios")
    assert not (tmp_path / "run.h5").exists()


def test_run_scenarios_file_not_hdf5(tmp_path, study):
    text = tmp_path / "scenarios.h5"
    text.write_text("not an HDF5 file\n")
    assert_usage_error(invoke("run", "-s", text, "-o", tmp_path / "run.h5"), str(text), "not a readable HDF5 file")
    # A run file is not a scenarios file either.
    assert_usage_error(invoke("run", "-s", study["run"], "-o", tmp_path / "run.h5"), "not a safeqp-scenarios file")
    assert not (tmp_path / "run.h5").exists()


def test_run_scenarios_for_another_robot(tmp_path):
    scen = tmp_path / "five_joints.h5"
    write_scenarios(scen, ScenarioSet([Scenario(np.zeros(5), (1.5, 0.0, 0.5))], seed=0, tries=1), Config())
    result = invoke("run", "-s", scen, "-o", tmp_path / "run.h5", "-j", "1")
    assert_usage_error(result, str(scen), "scenarios.0.q0 has 5 values", "6 joints")
    assert not (tmp_path / "run.h5").exists()


def test_run_config_override(tmp_path, study, write_config, wire_scenarios):
    (scen,) = _copy(study, tmp_path, "scenarios")
    # Its own scenarios keys: another seed and count (ignored, the file's scenarios are run) and a success test.
    override = write_config(tmp_path / "override.yaml", duration=0.2, sections={"limits": {"force_safe": 120.0}},
                            seed=STUDY_SEED + 5, count=7, success_tolerance=0.5)
    out = tmp_path / "run.h5"
    result = invoke("run", "--scenarios", scen, "--config", override, "--out", out, "--without-constraints", "-j", "1")
    assert result.exit_code == 0, result.text
    with h5py.File(out) as f:
        text = f["config"][()].decode()
        samples = f["without/s000/t"].shape[0]
    stored = read_scenarios(scen)[1]
    assert text == with_scenarios_of(load_config(override), stored).to_yaml()
    run_config = config_from_text(text)
    assert run_config.limits.force_safe == 120.0
    # The stored config says how the file's scenarios were drawn, and judges them by the override's test.
    assert (run_config.scenarios.seed, run_config.scenarios.count) == (stored.scenarios.seed, stored.scenarios.count)
    assert run_config.scenarios.success_tolerance == 0.5 != stored.scenarios.success_tolerance
    assert samples == 101  # simulated with the override's 0.2 s, not the stored 0.3 s
    # The other arm under the stored config would mix configs: refused.
    assert_usage_error(invoke("run", "-s", scen, "-o", out, "--with-constraints", "-j", "1"), "another config")


def test_run_interrupted_then_resumed(tmp_path, study, monkeypatch, h5_dump, assert_same_datasets):
    (scen,) = _copy(study, tmp_path, "scenarios")
    out = tmp_path / "run.h5"
    real = safeqp_cli.study.run_arms

    def interrupted(*args, on_done, **kwargs):
        count = []

        def done(arm, index, trace):
            on_done(arm, index, trace)
            count.append(index)
            if len(count) == 3:  # s000 in both arms, s001 without constraints
                raise KeyboardInterrupt

        return real(*args, on_done=done, **kwargs)

    monkeypatch.setattr(safeqp_cli.study, "run_arms", interrupted)
    # One scenario per task, so that the arms alternate and the interruption falls between them.
    monkeypatch.setattr(safeqp_cli.study, "SCENARIOS_PER_TASK", 1)
    result = invoke("run", "-s", scen, "-o", out, "-j", "1")
    assert result.exit_code == 130, result.text
    assert "interrupted" in result.text and "--resume" in result.text
    parts = tmp_path / "run.h5.parts"
    assert sorted(p.name for p in (parts / "without").iterdir()) == ["s000.h5", "s001.h5"]
    assert sorted(p.name for p in (parts / "with").iterdir()) == ["s000.h5"]
    partial = read_run(out)
    assert not partial.complete and len(partial.arms["without"]) == 2 and len(partial.arms["with"]) == 1

    # The partial file can be analysed: the scenarios finished in every arm (s000).
    analysis = tmp_path / "analysis"
    result = invoke("analyze", out, "-o", analysis)
    assert result.exit_code == 0, result.text
    assert "interrupted run" in result.text and "analysing the 1 scenarios" in result.text
    tables = json.loads((analysis / "tables.json").read_text())
    assert list(tables["table1"]) == ["without", "with"]
    assert [tables["summary"][arm]["scenarios"] for arm in ARMS] == [1, 1]

    calls = []

    def spy(*args, on_done, **kwargs):
        def done(arm, index, trace):
            calls.append((arm, index, trace is None))
            on_done(arm, index, trace)

        return real(*args, on_done=done, **kwargs)

    monkeypatch.setattr(safeqp_cli.study, "run_arms", spy)
    result = invoke("run", "-s", scen, "-o", out, "-j", "1", "--resume")
    assert result.exit_code == 0, result.text
    assert calls == [("without", 0, True), ("with", 0, True), ("without", 1, True),
                     ("with", 1, False), ("without", 2, False), ("with", 2, False)]
    assert read_run(out).complete and not parts.exists()
    assert_same_datasets(h5_dump(study["run"])[0], h5_dump(out)[0])
    # A complete file is left as it is: nothing to resume, as find-scenarios --resume says of a finished search.
    before = out.read_bytes()
    again = invoke("run", "-s", scen, "-o", out, "-j", "1", "--resume")
    assert again.exit_code == 0 and "already complete" in again.text and "nothing to resume" in again.text
    assert out.read_bytes() == before and not parts.exists()
    # Without --resume it still needs --overwrite; with both flags the run is made again.
    assert_usage_error(invoke("run", "-s", scen, "-o", out, "-j", "1"), "already holds the arm")
    redone = invoke("run", "-s", scen, "-o", out, "-j", "1", "--resume", "--overwrite")
    assert redone.exit_code == 0 and "already complete" not in redone.text and read_run(out).complete
    # The early return still checks the options of the run.
    assert_usage_error(invoke("run", "-s", scen, "-o", out, "-j", "0", "--resume"), "--workers")


# ----------------------------------------------------------------------------- analyze


def test_analyze_writes_tables_and_figures(study):
    folder = study["analysis"]
    assert sorted(p.name for p in folder.iterdir()) == sorted(FIGURES + ["tables.md", "tables.json"])
    assert [f"{name}.png" for name in FIGURE_NAMES] == FIGURES
    for name in FIGURES:
        assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    md = (folder / "tables.md").read_text()
    assert "Positive error (E_imp - E_lim > 0)" in md and "Positive error (F - F_safe > 0)" in md
    text = study["analyze_result"].text
    assert "Table I" in text and "Table II" in text and "11 PNG files" in text


def test_analyze_tables_json(study):
    tables = json.loads((study["analysis"] / "tables.json").read_text())
    assert {"table1", "table2"} <= set(tables)
    assert set(tables["table1"]) == set(ARMS) and set(tables["table2"]) == set(ARMS)
    for arm in ARMS:
        assert set(tables["table1"][arm]) == TABLE1_KEYS
        assert set(tables["table2"][arm]) == TABLE2_KEYS
    # The counts are those of the stored traces.
    run = read_run(study["run"])
    # Where they come from: the run file with its provenance, and what computed the tables.
    source = tables["source"]
    assert source["run_file"] == str(Path(study["run"]).resolve()) and source["run_complete"] is True
    assert source["scenarios_sha256"] == run.scenarios_sha256 and len(run.scenarios_sha256) == 64
    assert source["run"] == run.provenance and re.fullmatch("[0-9a-f]{40}", source["run"]["git_commit"])
    assert source["analysis"]["git_commit"] == source["run"]["git_commit"] and source["run"]["created"]
    assert {"safeqp_version", "git_commit", "created", "pinocchio_version"} <= set(source["analysis"])
    assert tables["excluded_degenerate"] == []
    dt_ = run.config.simulation.dt
    for arm, traces in run.arms.items():
        energy = sum(int(np.isfinite(t.approach_energy - t.approach_energy_limit).sum()) for t in traces)
        force = sum(int((~np.isnan(t.contact_force)).sum()) for t in traces)
        touching = [int((~np.isnan(t.contact_force)).reshape(t.samples, -1).any(axis=1).sum()) for t in traces]
        assert tables["table1"][arm]["samples"] == energy > 0
        assert tables["table2"][arm]["samples"] == force > 0
        assert tables["table2"][arm]["scenarios_with_contact"] == sum(n > 0 for n in touching) == 2
        assert tables["table2"][arm]["contact_seconds"] == pytest.approx(sum(touching) * dt_, rel=SECONDS_RTOL)


def test_analyze_lists_the_worst_scenarios_with_the_command_that_opens_each(study, write_config, tmp_path):
    # Limits the study's unconstrained motion exceeds, so that both lists have entries.
    config = write_config(tmp_path / "strict.yaml", explicit=study["explicit"], seed=STUDY_SEED,
                          sections={"limits": {"energy_safe": 0.01, "force_safe": 1.0}})
    run_path, analysis = tmp_path / "strict.h5", tmp_path / "analysis"
    assert invoke("run", "-s", study["scenarios"], "-c", config, "-o", run_path, "--without-constraints",
                  "-j", "1").exit_code == 0
    result = invoke("analyze", run_path, "-o", analysis)
    assert result.exit_code == 0, result.text
    worst = json.loads((analysis / "tables.json").read_text())["worst_scenarios"]
    run = read_run(run_path)
    for limit, excess in (("energy", lambda t: t.approach_energy - t.approach_energy_limit),
                          ("force", lambda t: t.contact_force - 1.0)):
        traces = run.arms["without"]
        peaks = {i: float(np.nanmax(excess(t), initial=-np.inf)) for i, t in zip(run.indices["without"], traces)}
        over = sorted((i for i in peaks if peaks[i] > 0), key=lambda i: -peaks[i])
        assert over, limit
        assert [(e["scenario"], e["excess"]) for e in worst[limit]] == [(i, peaks[i]) for i in over[:3]]
    for e in worst["energy"] + worst["force"]:
        assert e["command"] == f"safeqp show {run_path} --scenario {e['scenario']} --arm without"
        assert e["command"] in result.text
        assert f"`{e['command']}`" in (analysis / "tables.md").read_text()


def test_analyze_missing_file(tmp_path):
    missing = tmp_path / "none.h5"
    assert_usage_error(invoke("analyze", missing, "-o", tmp_path / "a"), str(missing), "file not found")


def test_analyze_not_a_run_file(tmp_path, study):
    assert_usage_error(invoke("analyze", study["scenarios"], "-o", tmp_path / "a"), str(study["scenarios"]),
                       "not a safeqp-run file")
    text = tmp_path / "run.h5"
    text.write_text("hello\n")
    assert_usage_error(invoke("analyze", text, "-o", tmp_path / "a"), str(text), "not a readable HDF5 file")
    assert not (tmp_path / "a" / "tables.json").exists()


# ----------------------------------------------------------------------------- compare

COMPARE_OUTPUTS = ["compare.json", "compare.md", "compare.png"]


@pytest.fixture(scope="module")
def soft_run(study, write_config):
    """The study's scenarios rerun with constraints under F_safe = 120 N (the study's config otherwise)."""
    folder = study["folder"]
    config = write_config(folder / "soft.yaml", explicit=study["explicit"], seed=STUDY_SEED,
                          sections={"limits": {"force_safe": 120.0}})
    out = folder / "soft.h5"
    result = invoke("run", "-s", study["scenarios"], "-c", config, "-o", out, "--with-constraints", "-j", "1")
    assert result.exit_code == 0, result.text
    return out


def test_compare_writes_one_row_per_run_labelled_by_the_differing_key(tmp_path, study, soft_run):
    out = tmp_path / "cmp"
    result = invoke("compare", study["run"], soft_run, "--out", out, "--resamples", "200")
    assert result.exit_code == 0, result.text
    assert sorted(p.name for p in out.iterdir()) == COMPARE_OUTPUTS
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    comparison = json.loads((out / "compare.json").read_text())
    assert set(comparison) == {"scenarios", "scenario_indices", "excluded_degenerate", "bootstrap", "rows", "source",
                               "until_s", "horizon_s"}
    assert comparison["scenarios"] == 3 and comparison["bootstrap"]["resamples"] == 200
    assert (comparison["until_s"], comparison["horizon_s"]) == (None, 0.3)  # the whole runs, of 0.3 s
    rows = comparison["rows"]
    assert [r["label"] for r in rows] == ["limits.force_safe=150.0", "limits.force_safe=120.0"]
    assert [(r["file"], r["arm"]) for r in rows] == [(str(Path(p).resolve()), "with") for p in (study["run"], soft_run)]
    assert set(rows[0]) == {"label", "scenarios", "energy", "force", "goal", "qp", "file", "arm"}
    assert comparison["source"]["differing_keys"] == ["limits.force_safe"]
    assert comparison["scenario_indices"] == [0, 1, 2]
    # The study's row holds the numbers of its analysis (the same sample sets).
    tables = json.loads((study["analysis"] / "tables.json").read_text())
    for part, table in (("energy", "table1"), ("force", "table2")):
        for key, value in tables[table]["with"].items():
            assert rows[0][part][key] == value, (part, key)
    assert rows[0]["qp"]["fallback_samples"] == tables["qp"]["with"]["fallback_samples"]
    run = read_run(study["run"])
    assert rows[0]["qp"]["slack_samples"] == sum(int((t.qp_slack > 0).sum()) for t in run.arms["with"])
    # Each scenario records the wall time per step of its lockstep batch.
    assert rows[0]["qp"]["step_cost_us"] > 0
    md = (out / "compare.md").read_text()
    assert "| limits.force_safe=120.0 |" in md and "200 resamples, seed 0" in md
    assert "Comparison over 3 scenarios" in result.text and "limits.force_safe=120.0" in result.text


def test_compare_reads_every_field_its_numbers_need(tmp_path, study, soft_run):
    # The command reads only COMPARE_FIELDS, one file at a time; the comparison of whole traces must be the same,
    # also on part of the scenarios (one missing in a file) and with a scenario left out as degenerate.
    from safeqp_cli.analysis.compare import COMPARE_FIELDS, build_comparison
    from safeqp_cli.store import read_run

    soft, run = shutil.copy(soft_run, tmp_path / "soft.h5"), shutil.copy(study["run"], tmp_path / "run.h5")
    with h5py.File(run, "r+") as f:
        del f["with/s002"]  # scenario 2 is then compared in no row
        f.attrs["complete"] = False
        f["without/s000/contact_degenerate"][5] = 1  # scenario 0 leaves the force columns of every row
    labels, common = ["soft", "free", "paper"], [0, 1]

    def comparison(fields):
        runs = [read_run(p, fields=fields) for p in (soft, run)]
        inputs = [(run.arms[arm], run.indices[arm], run.config) for run in runs for arm in ("without", "with")
                  if run.arms.get(arm)]
        rows = [(name, [dict(zip(ids, traces))[i] for i in common], config)
                for name, (traces, ids, config) in zip(labels, inputs)]
        return build_comparison(rows, resamples=50, baseline=2, scenario_ids=common)

    whole = comparison(None)
    assert whole["excluded_degenerate"] == [0] and whole["scenario_indices"] == common
    assert comparison(COMPARE_FIELDS) == whole
    result = invoke("compare", soft, run, "--arm", "both", "-o", tmp_path / "cmp", "--resamples", "50",
                    *(f"--label={name}" for name in labels), "--baseline", "paper")
    assert result.exit_code == 0, result.text
    written = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert [(r["label"], r["arm"]) for r in written["rows"]] == [("soft", "with"), ("free", "without"),
                                                                  ("paper", "with")]
    for row in written["rows"]:
        del row["file"], row["arm"]
    del written["source"]
    # Recorded by the command, which judged the whole runs.
    assert (written.pop("until_s"), written.pop("horizon_s")) == (None, 0.3)
    assert written == json.loads(json.dumps(whole))


def test_compare_refuses_existing_outputs_without_overwrite(tmp_path, study):
    out = tmp_path / "cmp"
    assert invoke("compare", study["run"], "--arm", "both", "-o", out, "--resamples", "50").exit_code == 0
    before = {name: _bytes(out / name) for name in COMPARE_OUTPUTS}
    assert_usage_error(invoke("compare", study["run"], "-o", out), str(out / "compare.md"), "--overwrite")
    assert {name: _bytes(out / name) for name in COMPARE_OUTPUTS} == before
    (out / "compare.md").unlink()  # any one output left is refused
    assert_usage_error(invoke("compare", study["run"], "-o", out), str(out / "compare.json"), "--overwrite")
    result = invoke("compare", study["run"], "-o", out, "--overwrite", "--seed", "3", "--resamples", "50")
    assert result.exit_code == 0, result.text
    comparison = json.loads((out / "compare.json").read_text())
    assert comparison["bootstrap"]["seed"] == 3 and [r["label"] for r in comparison["rows"]] == [str(study["run"])]


def test_compare_arm_both_gives_a_row_per_arm(tmp_path, study):
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "cmp", "--resamples", "50")
    assert result.exit_code == 0, result.text
    rows = json.loads((tmp_path / "cmp" / "compare.json").read_text())["rows"]
    assert [(r["label"], r["arm"]) for r in rows] == [("arm=without", "without"), ("arm=with", "with")]
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "named", "--resamples", "50",
                    "--label", "free", "--label", "paper")
    assert result.exit_code == 0, result.text
    rows = json.loads((tmp_path / "named" / "compare.json").read_text())["rows"]
    assert [r["label"] for r in rows] == ["free", "paper"]
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "bad", "--label", "one")
    assert_usage_error(result, "--label given 1 time for 2 rows")


def test_compare_baseline_names_the_row_the_goals_are_paired_with(tmp_path, study):
    labels = ("--label", "free", "--label", "paper")
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "cmp", "--resamples", "50", *labels,
                    "--baseline", "paper")
    assert result.exit_code == 0, result.text
    free, paper = json.loads((tmp_path / "cmp" / "compare.json").read_text())["rows"]
    assert paper["goal"]["vs_baseline"] is None and free["goal"]["vs_baseline"]["baseline"] == "paper"
    assert "goals lost / gained vs baseline" in (tmp_path / "cmp" / "compare.md").read_text()
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "bad", *labels, "--baseline", "pape")
    assert_usage_error(result, "--baseline 'pape': no row has that label", "'free', 'paper'")
    assert not (tmp_path / "bad").exists()
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "bad", "--label", "paper",
                    "--label", "paper", "--baseline", "paper")
    assert_usage_error(result, "--label 'paper' given twice")
    result = invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "bad", "--label", "free", "--label", " ")
    assert_usage_error(result, "--label number 2 is empty")


def test_compare_of_an_interrupted_run_uses_the_scenarios_finished_in_every_run(tmp_path, study):
    (run,) = _copy(study, tmp_path, "run")
    with h5py.File(run, "r+") as f:
        del f["with/s001"]
        f.attrs["complete"] = False
    result = invoke("compare", study["run"], run, "-o", tmp_path / "cmp", "--resamples", "50")
    assert result.exit_code == 0, result.text
    assert "comparing the 2 scenarios finished in every run" in result.text
    comparison = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert comparison["scenarios"] == 2 and comparison["scenario_indices"] == [0, 2]
    assert [r["run_complete"] for r in comparison["source"]["runs"]] == [True, False]
    assert [r["label"] for r in comparison["rows"]] == [str(study["run"]), str(run)]
    assert comparison["rows"][0]["energy"] == comparison["rows"][1]["energy"]  # the same traces


def test_compare_refuses_runs_of_other_scenarios(tmp_path, study):
    (run,) = _copy(study, tmp_path, "run")
    with h5py.File(run, "r+") as f:
        f.attrs["scenarios_sha256"] = "0" * 64
    result = invoke("compare", study["run"], run, "-o", tmp_path / "cmp")
    assert_usage_error(result, "different scenario sets", str(study["run"]), str(run))
    assert not (tmp_path / "cmp").exists()


def test_compare_refuses_a_missing_arm_and_bad_options(tmp_path, study, soft_run):
    assert_usage_error(invoke("compare", study["run"], soft_run, "--arm", "without", "-o", tmp_path / "c"),
                       str(soft_run), "has no arm 'without'", "it holds: with")
    assert_usage_error(invoke("compare", study["run"], "--arm", "neither", "-o", tmp_path / "c"), "--arm", "'neither'")
    assert_usage_error(invoke("compare", study["run"], study["run"], "-o", tmp_path / "c"), "given twice")
    missing = tmp_path / "none.h5"
    assert_usage_error(invoke("compare", study["run"], missing, "-o", tmp_path / "c"), str(missing), "file not found")
    assert not (tmp_path / "c").exists()


def test_compare_until_judges_longer_runs_as_the_runs_of_that_duration(tmp_path, study, write_config):
    # The study's 0.3-s run, judged over its first 0.2 s, against a 0.2-s run of the same scenarios: the same
    # comparison in every number but the step cost (wall time), the files and the horizon.
    short_config = write_config(tmp_path / "short.yaml", duration=0.2, explicit=study["explicit"], seed=STUDY_SEED)
    short = tmp_path / "short.h5"
    assert invoke("run", "-s", study["scenarios"], "-c", short_config, "-o", short, "-j", "1").exit_code == 0
    labels = ("--label", "free", "--label", "paper", "--resamples", "100")
    judged = invoke("compare", study["run"], "--arm", "both", "--until", "0.2", "-o", tmp_path / "judged", *labels)
    assert judged.exit_code == 0, judged.text
    assert "judged over 0 <= t <= 0.2 s" in judged.text
    whole = invoke("compare", short, "--arm", "both", "-o", tmp_path / "whole", *labels)
    assert whole.exit_code == 0, whole.text

    def numbers(folder):
        comparison = json.loads((folder / "compare.json").read_text())
        for row in comparison["rows"]:
            assert row["qp"].pop("step_cost_us") > 0
            del row["file"]
        horizon = comparison.pop("horizon_s")
        return {k: v for k, v in comparison.items() if k not in ("source", "until_s")}, comparison["until_s"], horizon

    (a, until, judged_at), (b, none, whole_at) = numbers(tmp_path / "judged"), numbers(tmp_path / "whole")
    assert a == b and (until, none) == (0.2, None) and judged_at == whole_at == 0.2  # pooled alike
    assert a["rows"][0]["force"]["contact_seconds"] > 0  # the horizon keeps contacts to compare
    assert "Every run judged over 0 <= t <= 0.2 s only" in (tmp_path / "judged" / "compare.md").read_text()
    # ... and the whole 0.3 s differ from them.
    assert invoke("compare", study["run"], "--arm", "both", "-o", tmp_path / "long", *labels).exit_code == 0
    assert numbers(tmp_path / "long")[0] != a
    for until, message in (("0.4", "beyond the run's simulated 0.3 s"), ("0.2001", "not a whole number"),
                           ("0", "must be a positive number"), ("inf", "must be a positive number"),
                           ("nan", "must be a positive number")):
        result = invoke("compare", study["run"], "--until", until, "-o", tmp_path / "bad")
        assert_usage_error(result, "--until", str(study["run"]), message)
    assert not (tmp_path / "bad").exists()


def _arriving_copy(study, path, sha256: str | None, at_goal: slice | None) -> Path:
    """The study's run copied to ``path``, its 'with' arm's scenario 0 at the goal over the samples
    ``at_goal`` (None: as run), and its scenarios renamed ``sha256`` (None: kept): another scenario set."""
    shutil.copy(study["run"], path)
    with h5py.File(path, "r+") as f:
        if at_goal is not None:
            f["with/s000/goal_error"][at_goal] = 0.005
            f["with/s000/goal_velocity"][at_goal] = 0.0
        if sha256 is not None:
            f.attrs["scenarios_sha256"] = sha256
    return path


def test_horizon_counts_the_goals_of_each_label_at_every_horizon(tmp_path, study):
    # Two scenario sets (the study's, and the same renamed), each with a run whose scenario 0 reaches the
    # goal over samples 100-149 and the study's own run, where nothing does in 0.3 s.
    other = "e" * 64
    arriving = [_arriving_copy(study, tmp_path / f"arriving_{i}.h5", sha, slice(100, 150))
                for i, sha in enumerate((None, other))]
    plain = [study["run"], _arriving_copy(study, tmp_path / "plain_1.h5", other, None)]
    labels = ("--label", "plain", "--label", "arriving") * 2
    out = tmp_path / "horizon"
    files = [plain[0], arriving[0], plain[1], arriving[1]]
    result = invoke("horizon", *files, *labels, "-o", out)
    assert result.exit_code == 0, result.text
    assert sorted(p.name for p in out.iterdir()) == ["horizon.json", "horizon.md", "horizon.png"]
    document = json.loads((out / "horizon.json").read_text())
    (free, arrived) = document["curves"]
    assert (free["label"], arrived["label"], arrived["scenarios"]) == ("plain", "arriving", 6)
    assert arrived["files"] == [str(p.resolve()) for p in arriving]
    goals = np.array(arrived["goals"])
    # The success test needs the 10 samples ending at T at the goal: T = 109 dt .. 149 dt, in both sets.
    assert np.flatnonzero(goals).tolist() == list(range(109, 150)) and set(goals[109:150]) == {2}
    assert not any(free["goals"])
    # The same count as compare --until at one of those horizons.
    assert invoke("compare", arriving[0], "--until", "0.24", "-o", tmp_path / "cmp", "--resamples", "20").exit_code == 0
    assert json.loads((tmp_path / "cmp" / "compare.json").read_text())["rows"][0]["goal"]["reached"] == goals[120] // 2
    md = (out / "horizon.md").read_text()
    assert "| arriving | 6 | 0 (+0) |" in md and "goals at 0.3 s" in md
    assert "Goals reached against the horizon" in result.text
    assert_usage_error(invoke("horizon", *files, *labels, "-o", out), str(out / "horizon.md"), "--overwrite")
    assert_usage_error(invoke("horizon", *files, "--label", "one", "-o", tmp_path / "bad"),
                       "--label given 1 time for 4")
    assert_usage_error(invoke("horizon", plain[0], arriving[0], "--label", "x", "--label", "x", "-o", tmp_path / "bad"),
                       str(arriving[0]), "--label 'x' already has a file of these scenarios")
    assert_usage_error(invoke("horizon", *files[:3], "--label", "plain", "--label", "arriving", "--label", "plain",
                              "-o", tmp_path / "bad"), "--label 'arriving' and 'plain' cover different scenario sets",
                       f"({files[2]} in one only)")
    assert_usage_error(invoke("horizon", plain[0], "--arm", "both", "-o", tmp_path / "bad"), "--arm", "'both'")
    assert not (tmp_path / "bad").exists()
    # An interrupted run of one set: every file of that set is counted over the scenarios finished in all.
    cut = tmp_path / "cut.h5"
    shutil.copy(arriving[0], cut)
    with h5py.File(cut, "r+") as f:
        del f["with/s001"]
    result = invoke("horizon", plain[0], cut, "--label", "plain", "--label", "cut", "-o", tmp_path / "partial")
    assert result.exit_code == 0, result.text
    assert "counting the 2 of its 3 scenarios finished in every file of its set" in " ".join(result.text.split())
    curves = json.loads((tmp_path / "partial" / "horizon.json").read_text())["curves"]
    assert [c["scenarios"] for c in curves] == [2, 2]


def test_pool_sums_the_comparisons_of_two_sets(tmp_path, study):
    """pool reads what compare writes: a comparison and the same with another scenario digest (a second set)."""
    first = tmp_path / "paper_set" / "compare"
    assert invoke("compare", study["run"], "--arm", "both", "-o", first, "--resamples", "50").exit_code == 0
    comparison = json.loads((first / "compare.json").read_text())
    second = tmp_path / "other" / "compare"
    second.mkdir(parents=True)
    (second / "compare.json").write_text(json.dumps({**comparison, "source": {"scenarios_sha256": "another set"}}))
    out = tmp_path / "pool"
    result = invoke("pool", first / "compare.json", second / "compare.json", "-o", out)
    assert result.exit_code == 0, result.text
    pooled = json.loads((out / "pool.json").read_text())
    assert pooled["sets"] == ["paper_set", "other"]
    assert [c["scenarios_sha256"] for c in pooled["source"]["comparisons"]] == \
        [comparison["source"]["scenarios_sha256"], "another set"] and "analysis" in pooled["source"]
    for pooled_row, row in zip(pooled["rows"], comparison["rows"]):
        assert pooled_row["label"] == row["label"]
        assert (pooled_row["scenarios"], pooled_row["goals"]) == (2 * row["scenarios"], 2 * row["goal"]["reached"])
    assert "paper_set, other" in (out / "pool.md").read_text() and "Pooled over 2 scenario sets" in result.text
    assert [entry["set"] for entry in pooled["per_set"]] == ["paper_set", "other"] and "Goals per set" in result.text
    assert_usage_error(invoke("pool", first / "compare.json", second / "compare.json", "-o", out),
                       str(out / "pool.md"), "--overwrite")
    assert_usage_error(invoke("pool", first / "compare.json", first / "compare.json", "-o", tmp_path / "p2"),
                       "given twice")
    copy = tmp_path / "copy" / "compare"
    shutil.copytree(first, copy)
    assert_usage_error(invoke("pool", first / "compare.json", copy / "compare.json", "-o", tmp_path / "p2"),
                       "compare the same scenarios")
    assert_usage_error(invoke("pool", out / "pool.json", "-o", tmp_path / "p2"), "pool.json", "not a compare.json")
    assert_usage_error(invoke("pool", study["run"], "-o", tmp_path / "p2"), "not JSON")
    (tmp_path / "bad.json").write_text("{rows")
    assert_usage_error(invoke("pool", tmp_path / "bad.json", "-o", tmp_path / "p2"), "bad.json", "not JSON")
    assert_usage_error(invoke("pool", tmp_path / "none.json", "-o", tmp_path / "p2"), "none.json", "cannot read")
    assert not (tmp_path / "p2").exists()


def test_run_refuses_leftover_checkpoints_without_resume_or_overwrite(tmp_path, study, monkeypatch, h5_dump,
                                                                     assert_same_datasets):
    (scen,) = _copy(study, tmp_path, "scenarios")
    out, parts = tmp_path / "run.h5", tmp_path / "run.h5.parts"
    real = safeqp_cli.study.run_arms

    def interrupted(*args, on_done, **kwargs):
        def done(arm, index, trace):
            on_done(arm, index, trace)
            raise KeyboardInterrupt

        return real(*args, on_done=done, **kwargs)

    monkeypatch.setattr(safeqp_cli.study, "run_arms", interrupted)
    assert invoke("run", "-s", scen, "-o", out, "-j", "1").exit_code == 130
    monkeypatch.setattr(safeqp_cli.study, "run_arms", real)
    index, checkpoint = _bytes(out), _bytes(parts / "without" / "s000.h5")
    for flags in ((), ("--with-constraints",)):
        result = invoke("run", "-s", scen, "-o", out, "-j", "1", *flags)
        assert_usage_error(result, str(parts), "checkpoints of an interrupted run", "--resume", "--overwrite")
        assert _bytes(out) == index and _bytes(parts / "without" / "s000.h5") == checkpoint
    result = invoke("run", "-s", scen, "-o", out, "-j", "1", "--overwrite")  # discards them and starts over
    assert result.exit_code == 0, result.text
    assert read_run(out).complete and not parts.exists()
    assert_same_datasets(h5_dump(study["run"])[0], h5_dump(out)[0])


def _search_config(tmp_path, write_config):
    """A cheap search: 0.2 s free motions and a success test that about half the tries pass."""
    return write_config(tmp_path / "search.yaml", duration=0.2, count=3, seed=20240611, success_tolerance=2.8,
                        success_velocity=1e3)


def test_find_scenarios_on_a_full_device_resumes_from_its_last_checkpoint(tmp_path, write_config, h5_dump,
                                                                           assert_same_datasets):
    """A device that fills up at the search's second checkpoint: exit code 1, a message naming the file and
    --resume, no traceback; the file keeps the first checkpoint (an incomplete search), and --resume, once there
    is space, ends with the uninterrupted search's datasets."""
    import errno

    import safeqp_cli.store

    cfg = _search_config(tmp_path, write_config)
    full = tmp_path / "full.h5"
    assert invoke("find-scenarios", cfg, "-o", full, "-j", "1").exit_code == 0
    out, real, calls = tmp_path / "s.h5", safeqp_cli.store.write_scenarios, []

    def filling(path, *args, **kwargs):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(safeqp_cli.store, "write_scenarios", filling)  # the command imports it when it runs
        result = invoke("find-scenarios", cfg, "-o", out, "-j", "1")
    assert result.exit_code == 1, result.text
    assert "no space left on the device" in result.text and "--resume" in result.text
    assert "Traceback" not in result.text
    partial, _, _ = read_scenarios(out)
    assert not partial.complete
    resumed = invoke("find-scenarios", cfg, "-o", out, "-j", "1", "--resume")
    assert resumed.exit_code == 0, resumed.text
    assert_same_datasets(h5_dump(full)[0], h5_dump(out)[0])


@pytest.mark.parametrize("stop_at", [0, 4], ids=["before-any-acceptance", "after-some"])
def test_find_scenarios_interrupted_then_resumed(tmp_path, write_config, monkeypatch, h5_dump,
                                                 assert_same_datasets, robot, stop_at):
    import safeqp_cli.scenarios as scenarios

    cfg = _search_config(tmp_path, write_config)
    full = tmp_path / "full.h5"
    assert invoke("find-scenarios", cfg, "-o", full, "-j", "1").exit_code == 0
    with h5py.File(full) as f:
        total_tries = int(f.attrs["tries"])
    assert total_tries > stop_at + 1
    real = scenarios.evaluate_try
    out = tmp_path / "s.h5"
    with pytest.MonkeyPatch.context() as patch:
        interrupt_search_at(patch, stop_at)
        result = invoke("find-scenarios", cfg, "-o", out, "-j", "1")
    assert result.exit_code == 130, result.text
    assert "interrupted" in result.text and "--resume" in result.text
    partial, _, _ = read_scenarios(out)
    accepted_before = sum(real(load_config(cfg), robot, None, i).accepted for i in range(stop_at))
    assert stop_at == 0 or accepted_before > 0
    assert (partial.complete, partial.tries, partial.accepted) == (False, stop_at, accepted_before)
    # An interrupted search is not a set of scenarios to run.
    assert_usage_error(invoke("run", "-s", out, "-o", tmp_path / "run.h5"), str(out), "interrupted scenario search",
                       "--resume")
    assert not (tmp_path / "run.h5").exists()
    # Without --resume the checkpoint is not replaced silently; a resume with other options is refused.
    before = _bytes(out)
    assert_usage_error(invoke("find-scenarios", cfg, "-o", out, "-j", "1"), str(out), "--overwrite")
    assert_usage_error(invoke("find-scenarios", cfg, "-o", out, "-j", "1", "--resume", "--seed", "1"),
                       str(out), "another config")
    assert _bytes(out) == before
    edited = tmp_path / "edited.h5"  # the checkpoint of a search whose URDF was edited since
    shutil.copy(out, edited)
    with h5py.File(edited, "r+") as f:
        text = f["robot_urdf"][()].decode()
        del f["robot_urdf"]
        f.create_dataset("robot_urdf", data=text + "<!-- edited since -->\n")
    assert_usage_error(invoke("find-scenarios", cfg, "-o", edited, "-j", "1", "--resume"), str(edited),
                       "another robot URDF")

    result = invoke("find-scenarios", cfg, "-o", out, "-j", "1", "--resume")
    assert result.exit_code == 0, result.text
    (d_full, a_full), (d_res, a_res) = h5_dump(full), h5_dump(out)
    assert_same_datasets(d_full, d_res)
    for key in ("seed", "tries", "accepted", "content_sha256", "complete"):
        assert a_full["/"][key] == a_res["/"][key], key
    assert bool(a_res["/"]["complete"])
    before = _bytes(out)
    result = invoke("find-scenarios", cfg, "-o", out, "-j", "1", "--resume")  # nothing left to do
    assert result.exit_code == 0 and "already complete" in result.text
    assert _bytes(out) == before


# ----------------------------------------------------------------------------- reproduction


def test_reproduction_sets_each_run_beside_the_paper(tmp_path, study):
    out, again = tmp_path / "rep", tmp_path / "again.h5"
    shutil.copy(study["run"], again)  # a second column of the same numbers, under another name
    result = invoke("reproduction", study["run"], again, "--label", "a", "--label", "b",
                    "--scenario50", study["run"], "--out", out, "--resamples", "50")
    assert result.exit_code == 0, result.text
    assert_usage_error(invoke("reproduction", study["run"], study["run"], "--out", tmp_path / "bad"), "given twice")
    (tmp_path / "other").mkdir()
    shutil.copy(study["run"], tmp_path / "other" / study["run"].name)  # two files named run.h5: folder/name
    named = invoke("reproduction", study["run"], tmp_path / "other" / study["run"].name, "--out", tmp_path / "rep2",
                   "--resamples", "5")
    assert named.exit_code == 0, named.text
    assert [c["label"] for c in json.loads((tmp_path / "rep2" / "reproduction.json").read_text())["columns"]] == \
        [f"{study['run'].parent.name}/run", "other/run"]
    assert_usage_error(invoke("reproduction", study["run"], again, "--label", "a", "--label", "a", "--out",
                              tmp_path / "bad"), "--label 'a' given twice")
    assert sorted(p.name for p in out.iterdir()) == ["reproduction.json", "reproduction.md", "reproduction.png"]
    report = json.loads((out / "reproduction.json").read_text())
    tables = json.loads((study["analysis"] / "tables.json").read_text())
    assert [c["label"] for c in report["columns"]] == ["a", "b"]
    for arm in ARMS:
        cells = report["columns"][0]["arms"][arm]
        assert cells["energy_pct"]["value"] == pytest.approx(tables["table1"][arm]["positive_error_pct"], rel=1e-12)
        assert cells["contact_scenarios"] == tables["table2"][arm]["scenarios_with_contact"]
    assert len(report["scenario50"]) == 2 * 3 and report["source"]["runs"][0]["run_file"] == str(study["run"].resolve())
    assert "| paper | a | b |" in result.text and "| paper | a | b |" in (out / "reproduction.md").read_text()
    assert_usage_error(invoke("reproduction", study["run"], "--out", out), "reproduction.md", "--overwrite")


def test_reproduction_refuses_a_run_without_both_arms_and_miscounted_labels(tmp_path, study, soft_run):
    assert_usage_error(invoke("reproduction", soft_run, "--out", tmp_path / "r"), str(soft_run), "needs both arms")
    assert_usage_error(invoke("reproduction", study["run"], "--label", "a", "--label", "b", "--out", tmp_path / "r"),
                       "--label given 2 times for 1 run files")
    assert not (tmp_path / "r").exists()
# ----------------------------------------------------------------------------- show

#: Playback of the show tests: the study's 0.3 s scenarios in floor(0.3 * 5 / 0.25) + 1 = 7 frames.
SHOW_FPS, SHOW_SPEED = 5, 0.25


def _show(study, out, *args):
    return invoke("show", study["run"], "--out", out, "--fps", SHOW_FPS, "--speed", SHOW_SPEED, *args)


def test_show_writes_the_dashboard_and_a_gif_of_the_frames_asked_for(tmp_path, study):
    from PIL import Image

    out = tmp_path / "show"
    result = _show(study, out, "--scenario", 1)
    assert result.exit_code == 0, result.text
    dashboard, gif = out / "scenario-001-dashboard.png", out / "scenario-001.gif"
    assert sorted(p.name for p in out.iterdir()) == [dashboard.name, gif.name]
    assert f"dashboard: {dashboard}" in result.text and f"animation: {gif}" in result.text
    with h5py.File(study["run"]) as f:
        t = f["with/s001/t"][()]
    expected = int(np.floor(round((t[-1] - t[0]) * SHOW_FPS / SHOW_SPEED, 6))) + 1
    assert expected == 7
    with Image.open(gif) as image:
        assert image.n_frames == expected
    assert dashboard.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = _bytes(gif)
    assert_usage_error(_show(study, out, "--scenario", 1), str(dashboard), "--overwrite")
    assert _bytes(gif) == before
    assert _show(study, out, "--scenario", 1, "--overwrite").exit_code == 0


def test_show_dashboard_curves_are_the_run_file_s_datasets(tmp_path, study, monkeypatch):
    import safeqp_cli.show

    figures = []
    real = safeqp_cli.show.write_dashboard
    monkeypatch.setattr(safeqp_cli.show, "write_dashboard", lambda *a, **k: figures.append(real(*a, **k)))
    result = _show(study, tmp_path, "--scenario", 1, "--video", "none")
    assert result.exit_code == 0, result.text
    assert [p.name for p in tmp_path.iterdir()] == ["scenario-001-dashboard.png"] and "animation" not in result.text
    lines = {line.get_gid(): line for ax in figures[0].axes for line in ax.get_lines() if line.get_gid()}
    with h5py.File(study["run"]) as f:
        for arm in ARMS:
            g = f[f"{arm}/s001"]
            assert np.asarray(lines[f"{arm}:goal_error"].get_ydata()).tobytes() == g["goal_error"][()].tobytes()
            for j in range(2):  # scenario 1 has two obstacles
                for name in ("approach_distance", "approach_energy", "approach_energy_limit", "approach_link"):
                    line = lines[f"{arm}:{name}:{j}"]
                    assert np.asarray(line.get_xdata()).tobytes() == g["t"][()].tobytes()
                    assert np.asarray(line.get_ydata()).tobytes() == g[name][:, j].tobytes(), (arm, name, j)
            force = g["contact_force"][()]
            touched = list(zip(*np.nonzero(np.isfinite(force).any(axis=0))))
            assert touched, arm  # the study's obstacles sit on the free motion: the robot touches them
            for j, link in touched:
                line = lines[f"{arm}:contact_force:{j}:{link}"]
                assert np.asarray(line.get_ydata()).tobytes() == force[:, j, link].tobytes()


def test_show_one_arm(tmp_path, study):
    result = _show(study, tmp_path, "--scenario", 0, "--arm", "without")
    assert result.exit_code == 0, result.text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario-000-dashboard.png", "scenario-000.gif"]


def test_show_refuses_unknown_scenarios_arms_and_playback(tmp_path, study, soft_run):
    out = tmp_path / "show"
    assert_usage_error(_show(study, out, "--scenario", 3), str(study["run"]), "has no scenario 3", "0-2")
    assert_usage_error(invoke("show", soft_run, "--scenario", 0, "--arm", "without", "--out", out),
                       str(soft_run), "has no arm 'without'", "it holds: with")
    assert_usage_error(_show(study, out, "--scenario", 0, "--arm", "neither"), "--arm", "'neither'")
    assert_usage_error(_show(study, out, "--scenario", 0, "--video", "avi"), "--video", "'avi'")
    assert_usage_error(invoke("show", study["run"], "--scenario", 0, "--speed", 0.001, "--out", out),
                       "--speed 0.001", "the smallest speed is fps * dt = 0.04")
    assert_usage_error(invoke("show", study["run"], "--scenario", 0, "--speed", 0, "--out", out),
                       "speed must be a finite number > 0")
    assert_usage_error(invoke("show", study["run"], "--scenario", 0, "--speed", "inf", "--out", out),
                       "speed must be a finite number > 0")
    assert_usage_error(invoke("show", study["run"], "--scenario", 0, "--fps", 0, "--out", out), "fps must be > 0")
    assert_usage_error(invoke("show", study["run"], "--scenario", 0, "--fps", -5, "--video", "none", "--out", out),
                       "fps must be > 0")  # checked without a video too
    assert not out.exists()


def test_show_of_a_scenario_not_finished_in_an_arm(tmp_path, study):
    (run,) = _copy(study, tmp_path, "run")
    with h5py.File(run, "r+") as f:
        del f["with/s001"]
        f.attrs["complete"] = False
    out = tmp_path / "show"
    assert_usage_error(invoke("show", run, "--scenario", 1, "--arm", "with", "--out", out),
                       "scenario 1 is not finished in arm with", "'with': 0, 2")
    assert not out.exists()
    result = invoke("show", run, "--scenario", 1, "--video", "none", "--out", out)  # both: the arm that has it
    assert result.exit_code == 0, result.text
    assert "not finished in arm 'with'; showing without" in result.text


def test_show_mp4_without_ffmpeg_is_a_usage_error(tmp_path, study, monkeypatch):
    from matplotlib import animation

    monkeypatch.setattr(animation.FFMpegWriter, "isAvailable", classmethod(lambda cls: False))
    assert_usage_error(_show(study, tmp_path / "show", "--scenario", 0, "--video", "mp4"), "--video mp4 needs ffmpeg",
                       "install ffmpeg", "--video gif")
    assert not (tmp_path / "show").exists()


def test_show_mp4(tmp_path, study):
    from safeqp_cli.show import mp4_available

    if not mp4_available():
        pytest.skip("ffmpeg is not installed")
    result = _show(study, tmp_path, "--scenario", 0, "--video", "mp4")
    assert result.exit_code == 0, result.text
    assert (tmp_path / "scenario-000.mp4").read_bytes()[4:8] == b"ftyp"


def _move_stored_urdf(run, study, tmp_path, keep_text: bool) -> None:
    """Make ``run`` look made in a checkout that is gone: its config's robot.urdf in a folder that no longer
    exists; without ``keep_text``, also without the stored URDF text, as a file of an older safeqp."""
    with h5py.File(run, "r+") as f:
        text = f["config"][()].decode()
        stored = load_config(study["config"]).robot.urdf
        del f["config"]
        f.create_dataset("config", data=text.replace(str(stored), str(tmp_path / "moved" / Path(stored).name)))
        if not keep_text:
            del f["robot_urdf"]


def test_show_of_a_run_whose_urdf_path_is_gone_draws_its_stored_urdf(tmp_path, study):
    """A run file holds the URDF text of its robot: drawn where the checkout that made it is gone, with no
    --config, the same dashboard as from the original file."""
    (run,) = _copy(study, tmp_path, "run")
    _move_stored_urdf(run, study, tmp_path, keep_text=True)
    for source, out in ((run, tmp_path / "moved"), (study["run"], tmp_path / "original")):
        result = _show_run(source, out, "--video", "none")
        assert result.exit_code == 0, result.text
    name = "scenario-000-dashboard.png"
    assert (tmp_path / "moved" / name).read_bytes() == (tmp_path / "original" / name).read_bytes()


def test_show_of_an_older_run_whose_urdf_is_gone_takes_config(tmp_path, study):
    (run,) = _copy(study, tmp_path, "run")
    _move_stored_urdf(run, study, tmp_path, keep_text=False)
    out = tmp_path / "show"
    assert_usage_error(_show_run(run, out), f"{run}:/config", "URDF file not found", "--config")
    result = _show_run(run, out, "--config", study["config"])
    assert result.exit_code == 0, result.text
    assert "is not the one" not in result.text  # the same robot, its URDF found elsewhere: no note


def test_show_notes_a_config_of_another_robot(tmp_path, study):
    """--config with another robot of as many joints and links draws it, and says that it is not the run's."""
    other = tmp_path / "ur5.yaml"
    other.write_text(f"extends: {Path(__file__).resolve().parent.parent / 'configs' / 'ur5.yaml'}\n")
    result = _show_run(study["run"], tmp_path / "show", "--config", other, "--video", "none")
    assert result.exit_code == 0, result.text
    assert "is not the one" in " ".join(result.text.split())


def _show_run(run, out, *args):
    return invoke("show", run, "--scenario", 0, "--out", out, "--fps", SHOW_FPS, "--speed", SHOW_SPEED, *args)


def test_a_run_of_another_duration_is_noted_by_run_and_by_compare(tmp_path, study, write_config):
    """run --config of another simulation.duration than the scenarios were found with says so, and compare of
    runs of different durations says that each row is judged over its own, naming the --until that aligns them."""
    longer = write_config(tmp_path / "longer.yaml", duration=0.4)
    run = tmp_path / "longer.h5"
    result = invoke("run", "-s", study["scenarios"], "-c", longer, "--with-constraints", "-o", run, "-j", "1")
    assert result.exit_code == 0, result.text
    assert f"{longer}: simulation.duration 0.4 s, where the scenarios were found with 0.3 s" in result.text
    assert "'safeqp compare --until 0.3'" in result.text
    same = invoke("run", "-s", study["scenarios"], "-c", study["config"], "--with-constraints", "-o",
                  tmp_path / "same.h5", "-j", "1")
    assert same.exit_code == 0 and "simulation.duration" not in same.text
    mixed = invoke("compare", study["run"], run, "--arm", "with", "-o", tmp_path / "cmp")
    assert mixed.exit_code == 0, mixed.text
    assert "the runs last 0.3, 0.4 s, and each row is judged over its own duration" in mixed.text
    assert "--until 0.3 judges every row up to the same time" in mixed.text
    aligned = invoke("compare", study["run"], run, "--arm", "with", "--until", 0.3, "-o", tmp_path / "cmp2")
    assert aligned.exit_code == 0 and "judged over its own duration" not in aligned.text


def test_a_config_that_sets_no_key_is_noted(tmp_path, study):
    """An empty config, or one of comments only, is the paper's setup: find-scenarios and run --config say so."""
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing set yet\n")
    result = invoke("find-scenarios", empty, "-o", tmp_path / "s.h5", "--count", 1, "-j", 1)
    assert result.exit_code == 0, result.text
    assert f"{empty} sets no key: the paper's setup (configs/paper.yaml) throughout" in result.text
    assert "sets no key" not in invoke("find-scenarios", study["config"], "-o", tmp_path / "t.h5").text


def test_find_scenarios_option_values_out_of_range_name_the_option(tmp_path, study):
    out = tmp_path / "s.h5"
    assert_usage_error(invoke("find-scenarios", study["config"], "-o", out, "--seed", "-1"), "--seed -1:",
                       "scenarios.seed")
    assert not out.exists()


def test_output_to_a_file_or_pipe_is_not_wrapped_at_80_columns(monkeypatch):
    """Tables of numbers printed to a pipe get PIPED_WIDTH columns (rich's default there is 80, which split numbers
    over two lines); a terminal, or COLUMNS when set, keeps its own width."""
    import io

    from safeqp_cli.cli.common import PIPED_WIDTH, _width

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv("COLUMNS", raising=False)
    assert _width(io.StringIO()) == PIPED_WIDTH >= 150 and _width(Terminal()) is None
    assert _width(None) is None  # a closed stream: 'safeqp ... >&-' leaves sys.stdout None
    closed = io.StringIO()
    closed.close()
    assert _width(closed) is None
    monkeypatch.setenv("COLUMNS", "100")
    assert _width(io.StringIO()) is None


def test_an_error_message_keeps_its_units_in_brackets(tmp_path):
    """Messages carry units as "[kg]": printed escaped, since rich would take them for markup and drop them."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("limits: {mass_model: reduced}\n")
    assert_usage_error(invoke("find-scenarios", bad, "-o", tmp_path / "s.h5"), "needs human.mass [kg] (or a")


def test_a_config_read_from_a_pipe_is_not_noted_as_empty(capsys):
    """The no-key note reads the config again: only a regular file is read twice (a pipe gives its text once)."""
    from safeqp_cli.cli.study import _note_no_key

    _note_no_key(Path("/dev/null"))  # not a regular file: read once, by load_config
    assert "sets no key" not in capsys.readouterr().err


def test_find_scenarios_with_bad_workers_leaves_no_output_folder(tmp_path):
    paper = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
    result = invoke("find-scenarios", paper, "--out", tmp_path / "new" / "s.h5", "--workers", 100000)
    assert_usage_error(result, "--workers 100000")
    assert not (tmp_path / "new").exists()
