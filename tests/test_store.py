"""The HDF5 result store: scenario files, run files, per-scenario checkpoints, atomic writes.

Synthetic traces and scenarios only (nothing is simulated), so every test runs in milliseconds.
"""

from __future__ import annotations

import hashlib

import h5py
import numpy as np
import pytest

from safeqp_cli import store
from safeqp_cli.store import scenario_files
from safeqp_cli.config import Config, with_overrides
from safeqp_cli.scenarios import Scenario, ScenarioSet
from safeqp_cli.store import (
    ARMS,
    RUN_KIND,
    SCENARIOS_KIND,
    RunWriter,
    StoreError,
    atomic_h5,
    content_hash,
    read_run,
    read_scenarios,
    run_arms,
    stored_urdf,
    urdf_sha256,
    write_scenarios,
)
from safeqp_cli.store.runs import _read_trace, _write_trace
from safeqp_cli.trace import FIELD_NAMES, FIELD_UNITS, FieldSpec, Trace

N_LINKS = 6


def _scenario_set(rng, obstacle_counts=(1, 3, 0), searched=True) -> ScenarioSet:
    """Random scenarios with the given numbers of obstacles; contact data as the search records it."""
    scenarios = [Scenario(rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2, 2, 3), rng.uniform(-1, 1, (k, 3)))
                 for k in obstacle_counts]
    n = len(scenarios)
    if not searched:
        return ScenarioSet(scenarios, seed=7, tries=n)
    return ScenarioSet(scenarios, seed=7, tries=5 * n, contact_time=rng.uniform(0, 5, n),
                       contact_link=rng.integers(2, 7, n).astype(float), contact_s=rng.random(n))


#: Fields a constraint may declare (safety.registry): stored and read back like the core fields.
DECLARED = (FieldSpec("impact_rows", "1", "(S,)", "impact rows", "int16"),
            FieldSpec("barrier_margin", "m/s", "(S, K)", "smallest margin"))


def _trace(rng, samples: int = 9, n_obstacles: int = 2, status: str = "completed", extra=()) -> Trace:
    """A trace of the right shapes and dtypes filled with random values, NaN scattered in the floats."""
    trace = Trace.allocate(samples, 6, n_obstacles, N_LINKS, extra)
    for name, values in trace.arrays.items():
        if values.dtype.kind == "f":
            values[...] = rng.normal(size=values.shape)
            values.reshape(-1)[::4] = np.nan
        elif name == "contact_degenerate":
            values[...] = rng.integers(0, 2, values.shape)
        else:
            values[...] = rng.integers(-1, 6, values.shape)
    trace.status = status
    trace.message = "" if status == "completed" else "joint speed too high"
    trace.goal_reached = bool(rng.integers(0, 2))
    return trace


def _assert_same_trace(read: Trace, written: Trace) -> None:
    names = [f.name for f in written.fields]
    assert sorted(read.arrays) == sorted(names)
    for name in names:
        a, b = read.arrays[name], written.arrays[name]
        assert (a.dtype, a.shape) == (b.dtype, b.shape), name
        assert a.tobytes() == b.tobytes(), name
    assert (read.status, read.message, read.goal_reached) == (written.status, written.message, written.goal_reached)


@pytest.fixture
def sset(rng):
    return _scenario_set(rng)


@pytest.fixture
def traces(rng, sset):
    """{arm: [trace per scenario of ``sset``]}; the second "without" trace diverged."""
    return {arm: [_trace(rng, n_obstacles=len(s.obstacles), status="diverged" if (arm, i) == ("without", 1)
                         else "completed") for i, s in enumerate(sset.scenarios)]
            for arm in ("without", "with")}


# ----------------------------------------------------------------------------- scenario files


def test_scenarios_round_trip(tmp_path, sset, monkeypatch):
    config = with_overrides(Config(), "scenarios", seed=7, count=3)
    # Two writes of the same content at different times.
    stamps = iter(["2024-01-01T00:00:00+00:00", "2024-06-01T12:00:00+00:00"])
    real = store.provenance
    monkeypatch.setattr(scenario_files, "provenance", lambda: {**real(), "created": next(stamps)})
    d1 = write_scenarios(tmp_path / "a.h5", sset, config)
    d2 = write_scenarios(tmp_path / "b.h5", sset, config)

    with h5py.File(tmp_path / "a.h5") as fa, h5py.File(tmp_path / "b.h5") as fb:
        assert fa.attrs["created"] != fb.attrs["created"]
        assert fa.attrs["content_sha256"] == fb.attrs["content_sha256"] == d1
        assert fa.attrs["kind"] == SCENARIOS_KIND
        assert (fa.attrs["seed"], fa.attrs["tries"], fa.attrs["accepted"]) == (7, 15, 3)
        assert fa["config"][()].decode() == config.to_yaml()
        assert fa["scenarios/q0"].attrs["unit"] == "rad" and fa["scenarios/obstacles"].attrs["unit"] == "m"
    assert d1 == d2

    back, back_config, digest = read_scenarios(tmp_path / "b.h5")
    assert digest == d1
    assert back_config == config
    assert (back.seed, back.tries, back.accepted) == (sset.seed, sset.tries, sset.accepted)
    for name, values in sset.arrays().items():
        np.testing.assert_array_equal(back.arrays()[name], values, err_msg=name)
    for got, want in zip(back.scenarios, sset.scenarios):
        assert got.q0.tobytes() == want.q0.tobytes() and got.goal.tobytes() == want.goal.tobytes()


def test_scenarios_file_stores_the_robots_urdf_outside_its_content_hash(tmp_path, sset):
    """The URDF text the search's robot was built from is kept beside the config; the content hash (which run
    files record as scenarios_sha256) stays that of the scenarios and config, as for a file without it."""
    with_urdf = write_scenarios(tmp_path / "a.h5", sset, Config(), urdf=URDF)
    without = write_scenarios(tmp_path / "b.h5", sset, Config())
    assert with_urdf == without == read_scenarios(tmp_path / "a.h5")[2]
    assert stored_urdf(tmp_path / "a.h5") == URDF and stored_urdf(tmp_path / "b.h5") is None
    with h5py.File(tmp_path / "a.h5") as f:
        assert f.attrs["robot_urdf_sha256"] == urdf_sha256(URDF)


def test_stored_urdf_refuses_other_files(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["kind"] = "something-else"
    with pytest.raises(StoreError, match="not a safeqp-run or safeqp-scenarios file"):
        stored_urdf(tmp_path / "other.h5")


def test_content_hash_changes_with_content(sset):
    config = Config()
    arrays = sset.arrays()
    base = content_hash(arrays, config.to_yaml())
    assert content_hash(dict(arrays), config.to_yaml()) == base
    moved = {**arrays, "q0": arrays["q0"] + np.finfo(float).eps * 4}
    assert content_hash(moved, config.to_yaml()) != base
    assert content_hash(arrays, with_overrides(config, "scenarios", seed=1).to_yaml()) != base


def test_scenarios_with_different_numbers_of_obstacles(tmp_path, rng):
    sset = _scenario_set(rng, obstacle_counts=(0, 1, 3, 2), searched=False)
    write_scenarios(tmp_path / "s.h5", sset, Config())
    with h5py.File(tmp_path / "s.h5") as f:
        obstacles = f["scenarios/obstacles"][()]
        assert "contact_time" not in f["scenarios"]  # explicit scenarios: no placement recorded
    assert obstacles.shape == (4, 3, 3)
    for i, k in enumerate((0, 1, 3, 2)):
        assert np.isnan(obstacles[i, k:]).all()
        assert np.isfinite(obstacles[i, :k]).all()
    back, _, _ = read_scenarios(tmp_path / "s.h5")
    for got, want in zip(back.scenarios, sset.scenarios):
        assert got.obstacles.shape == want.obstacles.shape
        assert got.obstacles.tobytes() == want.obstacles.tobytes()
    assert len(back.contact_time) == 0  # explicit scenarios carry no placement data


def test_scenarios_without_any_obstacle(tmp_path, rng):
    sset = _scenario_set(rng, obstacle_counts=(0, 0), searched=False)
    write_scenarios(tmp_path / "s.h5", sset, Config())
    back, _, _ = read_scenarios(tmp_path / "s.h5")
    assert [s.obstacles.shape for s in back.scenarios] == [(0, 3), (0, 3)]


def test_search_checkpoint_round_trip(tmp_path, rng):
    """A search under way is stored with complete = False, and read back as such (to be resumed)."""
    sset = _scenario_set(rng, obstacle_counts=(1, 1))
    sset.complete = False
    write_scenarios(tmp_path / "s.h5", sset, Config())
    with h5py.File(tmp_path / "s.h5") as f:
        assert not f.attrs["complete"]
    back, _, _ = read_scenarios(tmp_path / "s.h5")
    assert not back.complete and (back.tries, back.accepted) == (sset.tries, 2)
    np.testing.assert_array_equal(back.contact_link, sset.contact_link)
    sset.complete = True
    write_scenarios(tmp_path / "s.h5", sset, Config())
    assert read_scenarios(tmp_path / "s.h5")[0].complete


def test_search_checkpoint_before_the_first_acceptance(tmp_path):
    """A search interrupted (or checkpointed every 64 tries) before any try was accepted holds no scenario."""
    empty = ScenarioSet([], seed=3, tries=64, complete=False)
    write_scenarios(tmp_path / "s.h5", empty, Config())
    back, _, _ = read_scenarios(tmp_path / "s.h5")
    assert (back.seed, back.tries, back.accepted, back.complete) == (3, 64, 0, False)
    assert back.scenarios == [] and len(back.contact_time) == 0


# ----------------------------------------------------------------------------- run files


#: A URDF text as ``RobotModel.urdf`` holds it (the store treats it as opaque text).
URDF = '<robot name="r"><link name="base"/></robot>\n'


def _writer(tmp_path, sset, config=None, digest="d" * 64, arms=ARMS, urdf=URDF) -> RunWriter:
    return RunWriter(tmp_path / "run.h5", sset, digest, config or Config(), arms, urdf=urdf)


def _save_all(writer: RunWriter, traces: dict, arms=None) -> None:
    """Checkpoint every trace of ``arms`` (default: the writer's), scenario by scenario as ``run_arms`` does."""
    arms = arms or writer.arms
    for i in range(len(traces[arms[0]])):
        for arm in arms:
            writer.save(arm, i, traces[arm][i])


def test_run_round_trip(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset)
    writer.open()
    _save_all(writer, traces)
    assert writer.finish() is True
    assert not writer.parts.exists()  # checkpoints removed once the run file is complete

    run = read_run(tmp_path / "run.h5")
    assert run.complete
    assert run.scenarios_sha256 == "d" * 64
    assert run.config == Config()
    assert sorted(run.arms) == ["with", "without"]
    for arm, arm_traces in traces.items():
        assert len(run.arms[arm]) == len(arm_traces)
        for got, want in zip(run.arms[arm], arm_traces):
            _assert_same_trace(got, want)
    for got, want in zip(run.scenarios.scenarios, sset.scenarios):
        assert got.obstacles.tobytes() == want.obstacles.tobytes()
    with h5py.File(tmp_path / "run.h5") as f:
        assert f.attrs["kind"] == RUN_KIND
        assert sorted(f["with"]) == ["s000", "s001", "s002"]
        for name in FIELD_NAMES:
            assert f["with/s001"][name].attrs["unit"] == FIELD_UNITS[name]
        # Self-contained: the scenario groups are ordinary groups, not links to the (removed) checkpoints.
        assert all(isinstance(f[arm].get(n, getlink=True), h5py.HardLink) for arm in ARMS for n in f[arm])
    assert run_arms(tmp_path / "run.h5") == ("d" * 64, Config().to_yaml(), {"without": 3, "with": 3})
    assert run.robot_urdf == stored_urdf(tmp_path / "run.h5") == URDF
    with h5py.File(tmp_path / "run.h5") as f:
        assert f.attrs["robot_urdf_sha256"] == hashlib.sha256(URDF.encode()).hexdigest() == urdf_sha256(URDF)


def test_a_run_file_without_a_stored_urdf_reads_as_none(tmp_path, sset, traces):
    """A writer given no URDF text (a file of an older safeqp has none either) stores none, and reads as None."""
    writer = _writer(tmp_path, sset, urdf="")
    writer.open()
    _save_all(writer, traces)
    writer.finish()
    assert read_run(tmp_path / "run.h5").robot_urdf is None and stored_urdf(tmp_path / "run.h5") is None
    with h5py.File(tmp_path / "run.h5") as f:
        assert "robot_urdf" not in f and "robot_urdf_sha256" not in f.attrs


def test_index_file_is_readable_at_every_moment_of_a_run(tmp_path, sset, traces, monkeypatch):
    """While a run is under way, ``out`` is an index whose scenario groups link to the checkpoint files."""
    writer = _writer(tmp_path, sset)
    writer.open()
    run = read_run(tmp_path / "run.h5")  # valid before any scenario has finished
    assert not run.complete and run.arms == {"without": [], "with": []}
    assert run.config == Config() and len(run.scenarios.scenarios) == 3

    steps = [("without", 0), ("with", 0), ("without", 1)]
    for n, (arm, i) in enumerate(steps, start=1):
        writer.save(arm, i, traces[arm][i])
        with h5py.File(tmp_path / "run.h5") as f:
            assert not f.attrs["complete"] and f.attrs["kind"] == RUN_KIND
            held = [(a, name) for a in ARMS for name in f[a]]
            assert sorted(held) == sorted((a, f"s{j:03d}") for a, j in steps[:n])
            for a, name in held:
                link = f[a].get(name, getlink=True)
                assert isinstance(link, h5py.ExternalLink)
                assert link.filename == f"run.h5.parts/{a}/{name}.h5" and link.path == "/trace"
            np.testing.assert_array_equal(f[f"{arm}/s{i:03d}/q"][()], traces[arm][i].q)
    # The links are relative to the index file's folder, not to the reader's working directory.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    run = read_run(tmp_path / "run.h5")
    assert not run.complete
    assert {arm: run.indices[arm] for arm in ARMS} == {"without": [0, 1], "with": [0]}
    for arm, i in steps:
        _assert_same_trace(run.arms[arm][run.indices[arm].index(i)], traces[arm][i])
    assert run.finished_in_every_arm().keys() == {"without", "with"}
    assert [len(t) for t in run.finished_in_every_arm().values()] == [1, 1]  # scenario 0 only
    # A new index replaces the old one by rename: no temporary file is left beside it.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere", "run.h5", "run.h5.parts"]


def test_index_without_its_checkpoints_is_a_store_error(tmp_path, sset, traces):
    """An interrupted run file copied away from its .parts folder reports the dangling links."""
    writer = _writer(tmp_path, sset)
    writer.open()
    writer.save("without", 0, traces["without"][0])
    moved = tmp_path / "moved"
    moved.mkdir()
    (tmp_path / "run.h5").rename(moved / "run.h5")
    with pytest.raises(StoreError, match="a scenario cannot be read") as err:
        read_run(moved / "run.h5")
    assert str(moved / "run.h5") in str(err.value)


def test_checkpoints_resume_or_discard(tmp_path, sset, traces):
    first = _writer(tmp_path, sset)
    first.open()
    first.save("with", 0, traces["with"][0])
    first.save("with", 2, traces["with"][2])

    again = _writer(tmp_path, sset)  # a new process of the same run
    again.open(resume=True)
    assert again.done("with") == {0, 2}
    assert again.done("without") == set()
    run = read_run(tmp_path / "run.h5")  # the index written by open() holds the checkpoints found
    _assert_same_trace(run.arms["with"][1], traces["with"][2])  # stored under s002, second in order
    assert again.finish() is False  # incomplete: checkpoints kept for the next --resume
    assert again.done("with") == {0, 2}
    run = read_run(tmp_path / "run.h5")
    _assert_same_trace(run.arms["with"][1], traces["with"][2])
    with h5py.File(tmp_path / "run.h5") as f:
        assert sorted(f["with"]) == ["s000", "s002"]

    fresh = _writer(tmp_path, sset)
    fresh.open(overwrite=True)  # --overwrite discards the checkpoints and starts over
    assert fresh.done("with") == set()
    assert fresh.parts.is_dir()


def test_leftover_checkpoints_need_resume_or_overwrite(tmp_path, sset, traces):
    """A run over the checkpoints of an interrupted one neither reuses nor discards them silently."""
    first = _writer(tmp_path, sset)
    first.open()
    first.save("without", 0, traces["without"][0])
    before = (first.parts / "without" / "s000.h5").read_bytes()
    index = (tmp_path / "run.h5").read_bytes()
    for arms in (ARMS, ("with",)):
        with pytest.raises(StoreError, match="checkpoints of an interrupted run") as err:
            _writer(tmp_path, sset, arms=arms).open()
        assert str(first.parts) in str(err.value) and "--resume" in str(err.value) and "--overwrite" in str(err.value)
        assert (first.parts / "without" / "s000.h5").read_bytes() == before
        assert (tmp_path / "run.h5").read_bytes() == index
    resumed = _writer(tmp_path, sset)
    resumed.open(resume=True)
    assert resumed.done("without") == {0}
    discarded = _writer(tmp_path, sset)
    discarded.open(overwrite=True)
    assert discarded.done("without") == set()
    assert read_run(tmp_path / "run.h5").arms == {"without": [], "with": []}


def test_finished_is_a_complete_file_of_every_arm_of_the_same_run(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset)
    assert not writer.finished()  # no file yet
    writer.open()
    _save_all(writer, traces)
    assert not writer.finished()  # checkpoints only
    writer.finish()
    assert writer.finished() and _writer(tmp_path, sset, arms=("with",)).finished()
    assert not _writer(tmp_path, sset, digest="e" * 64).finished()  # other scenarios
    other = with_overrides(Config(), "simulation", duration=1.0)
    assert not _writer(tmp_path, sset, config=other).finished()  # another config
    writer.parts.mkdir()  # checkpoints left beside the file
    assert not writer.finished()
    writer.parts.rmdir()
    with h5py.File(tmp_path / "run.h5", "r+") as f:  # an arm short of a scenario, still marked complete
        del f["with"][sorted(f["with"])[-1]]
    assert not writer.finished() and _writer(tmp_path, sset, arms=("without",)).finished()
    (tmp_path / "run.h5").write_bytes(b"not a run file")
    assert not writer.finished()


def test_a_file_with_one_arm_has_not_finished_a_run_of_both(tmp_path, sset, traces):
    one = _writer(tmp_path, sset, arms=("with",))
    one.open()
    _save_all(one, traces)
    one.finish()
    assert one.finished() and not _writer(tmp_path, sset).finished()


def test_open_refuses_a_complete_arm_without_overwrite(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset)
    writer.open()
    _save_all(writer, traces)
    writer.finish()
    before = (tmp_path / "run.h5").read_bytes()
    for resume in (False, True):  # a complete file is not resumed over either
        with pytest.raises(StoreError, match="already holds the arm"):
            _writer(tmp_path, sset, arms=("with",)).open(resume=resume)
        assert (tmp_path / "run.h5").read_bytes() == before
        assert not writer.parts.exists()
    other = _writer(tmp_path, sset, digest="e" * 64, arms=("with",))
    with pytest.raises(StoreError, match="other scenarios, another config or another robot URDF"):
        other.open()
    assert (tmp_path / "run.h5").read_bytes() == before


@pytest.mark.parametrize("change", ["config", "scenarios", "urdf"])
def test_checkpoints_of_another_run_refuse_resume(tmp_path, sset, traces, change):
    """Checkpoints of other scenarios, another config or a URDF edited since are not resumed into this run."""
    writer = _writer(tmp_path, sset)
    writer.open()
    writer.save("without", 0, traces["without"][0])
    other = {"config": lambda: _writer(tmp_path, sset, config=with_overrides(Config(), "limits", force_safe=100.0)),
             "scenarios": lambda: _writer(tmp_path, sset, digest="e" * 64),
             "urdf": lambda: _writer(tmp_path, sset, urdf=URDF.replace('"r"', '"edited"'))}[change]()
    with pytest.raises(StoreError, match="checkpoints of another run") as err:
        other.open(resume=True)
    assert str(other.parts) in str(err.value)
    assert writer.done("without") == {0}  # the refused resume left the checkpoints alone
    other.open(overwrite=True)  # with --overwrite (no --resume) the old checkpoints are discarded
    assert other.done("without") == set()


def test_checkpoints_of_a_safeqp_that_did_not_store_the_urdf_resume(tmp_path, sset, traces):
    """Checkpoints signed by the scenarios and config alone (before run files held the URDF) resume into a run
    that has its URDF: that URDF is not known, and is taken to be this one."""
    older = _writer(tmp_path, sset, urdf="")
    older.open()
    older.save("without", 0, traces["without"][0])
    writer = _writer(tmp_path, sset)
    assert writer.signature != older.signature
    writer.open(resume=True)
    assert writer.done("without") == {0}


def test_finish_incomplete_keeps_parts(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset)
    writer.open()
    writer.save("without", 0, traces["without"][0])
    assert writer.finish() is False
    assert writer.done("without") == {0}
    run = read_run(tmp_path / "run.h5")
    assert not run.complete
    assert len(run.arms["without"]) == 1 and run.arms["with"] == []
    _assert_same_trace(run.arms["without"][0], traces["without"][0])
    with h5py.File(tmp_path / "run.h5") as f:
        assert not f.attrs["complete"]


def test_finish_keeps_compatible_arm_only(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset, arms=("without",))
    writer.open()
    _save_all(writer, traces)
    assert writer.finish() is True

    same = _writer(tmp_path, sset, arms=("with",))  # the other arm of the same run
    same.open()
    assert same.kept == ("without",)
    _save_all(same, traces)
    assert same.finish() is True
    run = read_run(tmp_path / "run.h5")
    assert sorted(run.arms) == ["with", "without"] and run.complete
    for got, want in zip(run.arms["without"], traces["without"]):
        _assert_same_trace(got, want)

    other = _writer(tmp_path, sset, config=with_overrides(Config(), "limits", force_safe=100.0), arms=("with",))
    other.open(overwrite=True)
    assert other.kept == ()
    _save_all(other, traces)
    other.finish()
    assert sorted(read_run(tmp_path / "run.h5").arms) == ["with"]  # arms of another config are dropped


def test_an_arm_of_another_robot_urdf_is_not_kept(tmp_path, sset, traces):
    """The arm of a file made with another URDF text is another run's: refused, and dropped with --overwrite; a
    file without a stored URDF (an older safeqp's) keeps its arm."""
    writer = _writer(tmp_path, sset, arms=("without",))
    writer.open()
    _save_all(writer, traces)
    writer.finish()
    edited = _writer(tmp_path, sset, arms=("with",), urdf=URDF.replace('"r"', '"edited"'))
    with pytest.raises(StoreError, match="another robot URDF"):
        edited.open()
    edited.open(overwrite=True)
    assert edited.kept == ()

    (tmp_path / "older").mkdir()
    older = _writer(tmp_path / "older", sset, arms=("without",), urdf="")
    older.open()
    _save_all(older, traces)
    older.finish()
    newer = _writer(tmp_path / "older", sset, arms=("with",))
    newer.open()
    assert newer.kept == ("without",)


def test_kept_arm_is_readable_while_the_other_runs(tmp_path, sset, traces):
    """Adding an arm to a file: mid-run, the index links the kept arm too, so the file keeps both."""
    writer = _writer(tmp_path, sset, arms=("without",))
    writer.open()
    _save_all(writer, traces)
    writer.finish()
    same = _writer(tmp_path, sset, arms=("with",))
    same.open()
    same.save("with", 1, traces["with"][1])
    run = read_run(tmp_path / "run.h5")
    assert not run.complete
    assert len(run.arms["without"]) == 3 and run.indices["with"] == [1]
    for got, want in zip(run.arms["without"], traces["without"]):
        _assert_same_trace(got, want)


def test_finish_is_incomplete_while_a_kept_arm_is_partial(tmp_path, sset, traces):
    """An interrupted two-arm run finished for one arm only is still incomplete (the other arm is partial)."""
    writer = _writer(tmp_path, sset)
    writer.open()
    writer.save("without", 0, traces["without"][0])
    assert writer.finish() is False

    resumed = _writer(tmp_path, sset, arms=("with",))
    resumed.open(resume=True)
    _save_all(resumed, traces)
    assert resumed.finish() is False
    run = read_run(tmp_path / "run.h5")
    assert len(run.arms["with"]) == 3 and len(run.arms["without"]) == 1
    assert not run.complete
    assert resumed.parts.is_dir()


def test_resume_one_arm_then_the_other(tmp_path, sset, traces):
    """An interrupted two-arm run resumed with --with-constraints, interrupted again, then --without-constraints:
    each resume keeps the other arm's scenarios, and the last one completes the file."""
    first = _writer(tmp_path, sset)
    first.open()
    first.save("without", 0, traces["without"][0])
    first.save("with", 0, traces["with"][0])
    with_only = _writer(tmp_path, sset, arms=("with",))
    with_only.open(resume=True)
    with_only.save("with", 1, traces["with"][1])
    without_only = _writer(tmp_path, sset, arms=("without",))
    without_only.open(resume=True)
    assert without_only.kept == ("with",)
    run = read_run(tmp_path / "run.h5")
    assert run.indices == {"with": [0, 1], "without": [0]}
    for i in (1, 2):
        without_only.save("without", i, traces["without"][i])
    assert without_only.finish() is False  # the with arm still lacks s002
    last = _writer(tmp_path, sset)
    last.open(resume=True)
    assert last.done("with") == {0, 1} and last.done("without") == {0, 1, 2}
    last.save("with", 2, traces["with"][2])
    assert last.finish() is True
    run = read_run(tmp_path / "run.h5")
    for arm in ARMS:
        for got, want in zip(run.arms[arm], traces[arm], strict=True):
            _assert_same_trace(got, want)


def test_read_run_orders_scenarios_by_index_past_999(tmp_path, rng):
    """Group names s999, s1000 sort wrongly as text; the traces must follow the scenario index."""
    n = 1002
    sset = ScenarioSet([Scenario(np.zeros(6), np.ones(3)) for _ in range(n)], seed=0, tries=n)
    writer = _writer(tmp_path, sset, arms=("with",))
    writer.open()
    indices = [9, 10, 100, 999, 1000, 1001]
    for index in indices:
        trace = _trace(rng, samples=2, n_obstacles=0)
        trace.arrays["t"][:] = index
        writer.save("with", index, trace)
    assert [int(t.t[0]) for t in read_run(tmp_path / "run.h5").arms["with"]] == indices  # the index file
    assert writer.finish() is False
    run = read_run(tmp_path / "run.h5")
    assert [int(t.t[0]) for t in run.arms["with"]] == indices
    with h5py.File(tmp_path / "run.h5") as f:
        assert {"s999", "s1000", "s1001"} <= set(f["with"])


def test_read_run_selected_arms(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset)
    writer.open()
    _save_all(writer, traces)
    writer.finish()
    assert list(read_run(tmp_path / "run.h5", arms=("with",)).arms) == ["with"]


def test_read_run_selected_fields(tmp_path, sset, traces):
    writer = _writer(tmp_path, sset)
    writer.open()
    _save_all(writer, traces)
    writer.finish()
    wanted = ("t", "q", "contact_force", "not_stored")  # a name no trace holds is left out
    run = read_run(tmp_path / "run.h5", fields=wanted)
    for arm, arm_traces in traces.items():
        for got, want in zip(run.arms[arm], arm_traces):
            assert list(got.arrays) == [spec.name for spec in got.fields] == ["t", "q", "contact_force"]
            for name in got.arrays:
                assert got.arrays[name].tobytes() == want.arrays[name].tobytes()
            assert (got.status, got.goal_reached) == (want.status, want.goal_reached)
    with h5py.File(tmp_path / "run.h5", "r+") as f:
        del f["with/s001/q"]
    with pytest.raises(StoreError, match="missing datasets \\['q'\\]"):
        read_run(tmp_path / "run.h5", fields=wanted)  # a field of every trace that is asked for and absent
    assert read_run(tmp_path / "run.h5", fields=("t",)).arms["with"][1].arrays.keys() == {"t"}


# ----------------------------------------------------------------------------- bad files


def test_missing_file(tmp_path):
    path = tmp_path / "nothing.h5"
    for read in (read_scenarios, read_run, run_arms):
        with pytest.raises(StoreError, match="file not found") as err:
            read(path)
        assert str(path) in str(err.value)


def test_not_hdf5(tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("q0, goal\n1, 2\n")
    for read in (read_scenarios, read_run, run_arms):
        with pytest.raises(StoreError, match="not a readable HDF5 file") as err:
            read(path)
        assert str(path) in str(err.value)


def test_wrong_kind(tmp_path, sset, traces):
    scen = tmp_path / "scenarios.h5"
    write_scenarios(scen, sset, Config())
    writer = _writer(tmp_path, sset, arms=("with",))
    writer.open()
    writer.save("with", 0, traces["with"][0])
    assert writer.finish() is False
    run = writer.out
    bare = tmp_path / "bare.h5"
    with h5py.File(bare, "w") as f:
        f["x"] = 1

    for read in (read_run, run_arms):
        with pytest.raises(StoreError, match=f"not a {RUN_KIND} file") as err:
            read(scen)
        assert str(scen) in str(err.value) and SCENARIOS_KIND in str(err.value)
    with pytest.raises(StoreError, match=f"not a {SCENARIOS_KIND} file") as err:
        read_scenarios(run)
    assert str(run) in str(err.value)
    for read in (read_scenarios, read_run):
        with pytest.raises(StoreError, match="no 'kind' attribute") as err:
            read(bare)
        assert str(bare) in str(err.value)


def test_scenarios_file_without_config(tmp_path, sset):
    path = tmp_path / "s.h5"
    write_scenarios(path, sset, Config())
    with h5py.File(path, "a") as f:
        del f["config"]
    with pytest.raises(StoreError, match="no 'config' dataset") as err:
        read_scenarios(path)
    assert str(path) in str(err.value)


def test_damaged_file_is_a_store_error(tmp_path, sset, traces):
    """A file whose header opens but whose compressed data is overwritten fails on reading, as a StoreError."""
    writer = _writer(tmp_path, sset)
    writer.open()
    big = [_trace(np.random.default_rng(1), samples=4000, n_obstacles=1) for _ in range(3)]
    _save_all(writer, {"without": big, "with": big})
    writer.finish()
    data = bytearray((tmp_path / "run.h5").read_bytes())
    middle = len(data) // 2
    data[middle:middle + 8192] = b"\xff" * 8192
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(bytes(data))
    # Where the damage lands decides which read fails (a chunk's data or an object header): either way,
    # a StoreError naming the file, never a raw h5py OSError or KeyError.
    with pytest.raises(StoreError, match="damaged HDF5 file|a scenario cannot be read") as err:
        read_run(damaged)
    assert str(damaged) in str(err.value)


# ----------------------------------------------------------------------------- atomic writes


def test_atomic_writer_leaves_nothing_when_the_body_raises(tmp_path):
    target = tmp_path / "out.h5"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_h5(target) as f:
            f["x"] = np.arange(3)
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_atomic_writer_keeps_the_old_file_when_the_body_raises(tmp_path):
    target = tmp_path / "out.h5"
    with atomic_h5(target) as f:
        f["x"] = np.arange(3)
    before = target.read_bytes()
    with pytest.raises(KeyError):
        with atomic_h5(target) as f:
            f["x"] = np.arange(5)
            raise KeyError("late failure")
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.h5"]
    with atomic_h5(target) as f:  # a successful write replaces it
        f["x"] = np.arange(5)
    with h5py.File(target) as f:
        np.testing.assert_array_equal(f["x"][()], np.arange(5))
    assert [p.name for p in tmp_path.iterdir()] == ["out.h5"]


def test_declared_fields_round_trip(rng, tmp_path):
    """Fields declared by constraints are stored with their unit, shape and description and read back
    as they were, specs included."""
    trace = _trace(rng, extra=DECLARED)
    io_file = tmp_path / "t.h5"
    with h5py.File(io_file, "w") as f:
        _write_trace(f.create_group("trace"), trace)
    with h5py.File(io_file, "r") as f:
        read = _read_trace(f["trace"])
        assert f["trace/barrier_margin"].attrs["unit"] == "m/s" and f["trace/barrier_margin"].attrs["shape"] == "(S, K)"
    _assert_same_trace(read, trace)
    assert {f.name: (f.unit, f.shape, f.dtype) for f in read.fields[-2:]} == {
        "barrier_margin": ("m/s", "(S, K)", "float64"), "impact_rows": ("1", "(S,)", "int16")}
