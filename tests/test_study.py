"""Running a study: every scenario in both arms, on one or two workers, interrupted and resumed."""

from __future__ import annotations

import numpy as np
import pytest

import safeqp_cli.study

from safeqp_cli.config import load_config
from safeqp_cli.scenarios import explicit_scenarios
from safeqp_cli.store import RunWriter, StoreError, read_run, write_scenarios
from safeqp_cli.study import run_arms
from safeqp_cli.store.runs import TIMING_ATTRS
from safeqp_cli.trace import FIELD_NAMES

ARMS = ("without", "with")
#: Provenance attributes, which differ between two writes of the same run.
#: Attributes that differ between two runs of the same inputs: when and from which tree, and wall times.
PROVENANCE = {"created", "git_commit", "git_dirty", *TIMING_ATTRS}


class Interrupt(Exception):
    """Stands for a Ctrl-C after some scenarios were checkpointed."""


@pytest.fixture(scope="module")
def study(tmp_path_factory, write_config, wire_scenarios):
    """Config, scenarios and digest of the small explicit study (1, 2 and 0 obstacles, 0.3 s)."""
    folder = tmp_path_factory.mktemp("study")
    config = load_config(write_config(folder / "config.yaml", explicit=wire_scenarios))
    sset = explicit_scenarios(config)
    digest = write_scenarios(folder / "scenarios.h5", sset, config)
    return config, sset, digest


def _run(folder, study, workers=1, resume=False, overwrite=False, on_done=None):
    config, sset, digest = study
    writer = RunWriter(folder / "run.h5", sset, digest, config, ARMS)
    writer.open(resume=resume, overwrite=overwrite)
    todo = run_arms(config, sset, ARMS, writer, workers=workers, resume=resume, on_done=on_done)
    return writer, todo


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory, study):
    """The uninterrupted run on one worker: its file and every on_done call."""
    folder = tmp_path_factory.mktemp("serial")
    calls = []
    writer, todo = _run(folder, study, on_done=lambda arm, i, trace: calls.append((arm, i, trace)))
    assert writer.finish() is True
    return writer.out, todo, calls


def test_run_arms_simulates_every_scenario_in_every_arm(serial_run, study):
    path, todo, calls = serial_run
    # The work list is scenario by scenario, both arms of each together: an interrupted run holds comparable arms.
    expected = [(arm, i) for i in range(3) for arm in ARMS]
    assert todo == expected
    # Tasks hold SCENARIOS_PER_TASK scenarios of one arm; they are reported task by task.
    per_task = safeqp_cli.study.SCENARIOS_PER_TASK
    blocks = [range(start, min(start + per_task, 3)) for start in range(0, 3, per_task)]
    assert [(arm, i) for arm, i, _ in calls] == [(arm, i) for block in blocks for arm in ARMS for i in block]
    assert all(trace is not None for *_, trace in calls)
    run = read_run(path)
    assert run.complete
    # The arms are what they say: safety rows only in the constrained arm, and it changes the motion
    # of the scenario whose obstacle sits on the arm's path.
    for trace in run.arms["without"]:
        assert not trace.qp_rows.any()
    with_rows = [int(t.qp_rows.max()) for t in run.arms["with"]]
    assert with_rows[0] >= 1 and with_rows[1] >= 1 and with_rows[2] == 0
    assert run.arms["with"][2].q.tobytes() == run.arms["without"][2].q.tobytes()  # no obstacle: same motion


def test_one_scenario_per_task_gives_the_same_file(tmp_path, serial_run, study, monkeypatch, h5_dump,
                                                   assert_same_datasets):
    """Scenarios stepped in lockstep or one by one: the same datasets, bit for bit."""
    monkeypatch.setattr(safeqp_cli.study, "SCENARIOS_PER_TASK", 1)
    writer, _ = _run(tmp_path, study)
    assert writer.finish() is True
    assert_same_datasets(h5_dump(serial_run[0])[0], h5_dump(writer.out)[0])


def test_two_workers_give_bitwise_identical_traces(tmp_path, serial_run, study, h5_dump, assert_same_datasets):
    path, _, calls = serial_run
    writer, todo = _run(tmp_path, study, workers=2)
    assert writer.finish() is True
    serial, parallel = read_run(path), read_run(writer.out)
    for arm in ARMS:
        for i, (a, b) in enumerate(zip(serial.arms[arm], parallel.arms[arm], strict=True)):
            for name in FIELD_NAMES:
                assert a.arrays[name].tobytes() == b.arrays[name].tobytes(), (arm, i, name)
            assert (a.status, a.goal_reached) == (b.status, b.goal_reached)
    assert_same_datasets(h5_dump(path)[0], h5_dump(writer.out)[0])


def test_resume_skips_checkpointed_scenarios(tmp_path, serial_run, study, monkeypatch, h5_dump, assert_same_datasets):
    path, _, _ = serial_run
    # One scenario per task, so that the arms alternate and the interruption falls between them.
    monkeypatch.setattr(safeqp_cli.study, "SCENARIOS_PER_TASK", 1)
    saved = []

    def stop_after_three(arm, index, trace):
        saved.append((arm, index))
        if len(saved) == 3:
            raise Interrupt

    with pytest.raises(Interrupt):
        _run(tmp_path, study, on_done=stop_after_three)
    writer = RunWriter(tmp_path / "run.h5", study[1], study[2], study[0], ARMS)
    assert writer.done("without") == {0, 1} and writer.done("with") == {0}
    # Nothing is left to do on an interruption: the run file already holds the finished scenarios.
    partial = read_run(writer.out)
    assert not partial.complete and partial.indices == {"without": [0, 1], "with": [0]}
    full = read_run(path)
    for arm, i in saved:
        got = partial.arms[arm][partial.indices[arm].index(i)]
        assert got.q.tobytes() == full.arms[arm][i].q.tobytes(), (arm, i)

    calls = []
    writer, todo = _run(tmp_path, study, resume=True, on_done=lambda arm, i, trace: calls.append((arm, i, trace)))
    assert todo == [("with", 1), ("without", 2), ("with", 2)]
    assert [(arm, i, trace is None) for arm, i, trace in calls] == [
        ("without", 0, True), ("with", 0, True), ("without", 1, True),
        ("with", 1, False), ("without", 2, False), ("with", 2, False)]
    assert writer.finish() is True
    resumed = read_run(writer.out)
    assert resumed.complete and not writer.parts.exists()

    (d_full, a_full), (d_res, a_res) = h5_dump(path), h5_dump(writer.out)
    assert_same_datasets(d_full, d_res)
    assert sorted(a_full) == sorted(a_res)
    for name in a_full:
        keys = set(a_full[name]) - PROVENANCE
        assert keys == set(a_res[name]) - PROVENANCE, name
        for key in keys:
            assert np.array_equal(a_full[name][key], a_res[name][key]), (name, key)


def test_without_resume_everything_is_simulated_again(tmp_path, study):
    writer, _ = _run(tmp_path, study)
    with pytest.raises(StoreError, match="checkpoints of an interrupted run"):  # neither --resume nor --overwrite
        _run(tmp_path, study)
    assert writer.done("without") == {0, 1, 2}
    calls = []
    writer, todo = _run(tmp_path, study, overwrite=True, on_done=lambda arm, i, trace: calls.append(trace))
    assert len(todo) == 6 and all(trace is not None for trace in calls)
