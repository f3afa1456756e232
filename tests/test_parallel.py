"""parallel.py: local worker pools and the Dask executor give the results of one process, bit for bit."""

from __future__ import annotations

import contextlib
import multiprocessing
import os

import pytest

from safeqp_cli.config import Config, with_overrides
from safeqp_cli.parallel import Executor, LocalPool, SchedulerUnreachable, map_tasks
from safeqp_cli.scenarios import evaluate_tries, evaluate_try, search_scenarios
from safeqp_cli.study import simulate_task
from safeqp_cli.trace import FIELD_NAMES

distributed = pytest.importorskip("dask.distributed", reason="the cluster extra (dask[distributed]) is not installed")

#: A cheap search: 0.2 s tries whose success test accepts about half of them.
RELAXED = {"success_tolerance": 10.0, "success_velocity": 10.0, "count": 3, "seed": 11}


def _relaxed_config() -> Config:
    config = with_overrides(Config(), "simulation", duration=0.2)
    return with_overrides(config, "scenarios", **RELAXED)


@pytest.fixture(scope="module")
def cluster():
    """A two-process Dask cluster on this machine."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


def _same_tries(a, b) -> None:
    assert [r.index for r in a] == [r.index for r in b]
    for x, y in zip(a, b):
        assert x.accepted == y.accepted
        if x.accepted:
            assert x.scenario.q0.tobytes() == y.scenario.q0.tobytes()
            assert x.scenario.obstacles.tobytes() == y.scenario.obstacles.tobytes()
            assert (x.contact_time, x.contact_link, x.contact_s) == (y.contact_time, y.contact_link, y.contact_s)


def _pid(config, robot, context, item) -> int:
    """A task answering which worker process ran it."""
    return os.getpid()


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_local_pool_serves_several_maps_and_ends_its_workers():
    """A started pool answers two maps in order, with the results of one process; leaving it ends its workers."""
    config = _relaxed_config()
    with LocalPool(config, 2) as pool:
        pool.wait_ready()
        first = list(pool.map(evaluate_tries, [range(0, 3), range(3, 5)]))
        second = list(pool.map(evaluate_tries, [range(3, 5)]))
        pids = set(pool.map(_pid, range(8)))
    _same_tries(first[1], second[0])
    _same_tries(first[0] + first[1], list(map_tasks(evaluate_try, config, range(5), 1)))
    assert len(pids) == 2 and os.getpid() not in pids
    assert all(_gone(pid) for pid in pids)


def test_a_consumer_that_fails_ends_the_workers():
    """An exception in the loop that consumes map_tasks, closed as the search and the run close it,
    ends the pool's workers at once."""
    before = set(multiprocessing.active_children())
    with pytest.raises(RuntimeError, match="consumer"):
        with contextlib.closing(map_tasks(_pid, _relaxed_config(), range(100), 2)) as results:
            for _ in results:
                raise RuntimeError("consumer failed")
    assert set(multiprocessing.active_children()) <= before


def test_local_pool_keeps_order_and_results():
    """Two spawned workers yield the tries in order with the results of one process."""
    config = _relaxed_config()
    _same_tries(list(map_tasks(evaluate_try, config, range(8), 2)), list(map_tasks(evaluate_try, config, range(8), 1)))


def test_dask_search_equals_local_search(cluster):
    """The scenario search on a Dask cluster accepts the same tries as a local one."""
    config = _relaxed_config()
    on_dask = search_scenarios(config, workers=Executor("dask", scheduler=cluster.scheduler_address))
    local = search_scenarios(config, workers=1)
    assert on_dask.tries == local.tries and on_dask.accepted == local.accepted == RELAXED["count"]
    for a, b in zip(on_dask.scenarios, local.scenarios):
        assert a.q0.tobytes() == b.q0.tobytes() and a.obstacles.tobytes() == b.obstacles.tobytes()


def test_dask_runs_equal_local_runs(cluster):
    """Per-scenario simulations sent to Dask (with the scenarios scattered once) match local ones bitwise."""
    config = _relaxed_config()
    scenarios = search_scenarios(config, workers=1).scenarios
    # One scenario per task locally, several per task on the cluster: lockstep batches change no bit.
    singles = [(arm, [i]) for i in range(len(scenarios)) for arm in ("without", "with")]
    blocks = [(arm, list(range(len(scenarios)))) for arm in ("without", "with")]
    executor = Executor("dask", scheduler=cluster.scheduler_address)
    remote = sorted(sum(map_tasks(simulate_task, config, blocks, executor, context=scenarios), []), key=lambda r: r[1])
    local = sum(map_tasks(simulate_task, config, singles, 1, context=scenarios), [])
    assert len(remote) == len(local) == 2 * len(scenarios)
    for (arm_r, i_r, trace_r), (arm_l, i_l, trace_l) in zip(remote, local):
        assert (arm_r, i_r) == (arm_l, i_l)
        for name in FIELD_NAMES:
            assert trace_r.arrays[name].tobytes() == trace_l.arrays[name].tobytes(), name


def test_dask_executor_needs_a_scheduler():
    with pytest.raises(ValueError, match="scheduler"):
        list(map_tasks(evaluate_try, Config(), range(1), Executor("dask")))


def test_an_unreachable_scheduler_is_an_error_that_names_it(monkeypatch):
    """A client that cannot connect (here made to time out at once) ends the map with SchedulerUnreachable."""
    def no_scheduler(address, **kwargs):
        raise TimeoutError(f"Timed out trying to connect to {address} after 30 s")

    monkeypatch.setattr(distributed, "Client", no_scheduler)
    with pytest.raises(SchedulerUnreachable, match=r"--scheduler tcp://127.0.0.1:1: cannot connect \(Timed out"):
        list(map_tasks(evaluate_try, Config(), range(1), Executor("dask", 1, "tcp://127.0.0.1:1")))


def test_an_unreachable_scheduler_leaves_no_output(monkeypatch, tmp_path, wire_scenarios):
    """run and find-scenarios connect before they write: no run index, no checkpoints, no scenarios file."""
    import yaml
    from typer.testing import CliRunner

    from safeqp_cli.cli import app

    def no_scheduler(address, **kwargs):
        raise TimeoutError(f"Timed out trying to connect to {address} after 30 s")

    runner = CliRunner()
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"simulation": {"duration": 0.2}, "scenarios": {"explicit": wire_scenarios}}))
    assert runner.invoke(app, ["find-scenarios", str(cfg), "--out", str(tmp_path / "s.h5")]).exit_code == 0
    monkeypatch.setattr(distributed, "Client", no_scheduler)
    remote = ["--executor", "dask", "--scheduler", "tcp://127.0.0.1:1"]
    result = runner.invoke(app, ["run", "-s", str(tmp_path / "s.h5"), "-o", str(tmp_path / "r.h5"), *remote])
    assert result.exit_code == 2 and "tcp://127.0.0.1:1: cannot connect" in result.output
    cfg.write_text(yaml.safe_dump({"simulation": {"duration": 0.2}, "scenarios": RELAXED}))
    result = runner.invoke(app, ["find-scenarios", str(cfg), "--out", str(tmp_path / "d.h5"), *remote])
    assert result.exit_code == 2 and "cannot connect" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "s.h5"]


def test_cli_find_scenarios_on_dask(cluster, tmp_path, h5_dump, assert_same_datasets):
    """`find-scenarios --executor dask --scheduler ADDRESS` writes the file a local search writes."""
    import yaml
    from typer.testing import CliRunner

    from safeqp_cli.cli import app

    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"simulation": {"duration": 0.2}, "scenarios": RELAXED}))
    runner = CliRunner()
    remote = runner.invoke(app, ["find-scenarios", str(cfg), "--out", str(tmp_path / "d.h5"),
                                 "--executor", "dask", "--scheduler", cluster.scheduler_address])
    local = runner.invoke(app, ["find-scenarios", str(cfg), "--out", str(tmp_path / "l.h5"), "--workers", "1"])
    assert remote.exit_code == 0, remote.output
    assert local.exit_code == 0, local.output
    assert_same_datasets(h5_dump(tmp_path / "d.h5")[0], h5_dump(tmp_path / "l.h5")[0])
    bad = runner.invoke(app, ["find-scenarios", str(cfg), "--out", str(tmp_path / "x.h5"), "--executor", "dask"])
    assert bad.exit_code == 2 and "--scheduler" in bad.output


def test_runs_sent_to_one_cluster_at_once_get_their_own_results(cluster):
    """Two runs of different configs on one cluster at the same time, as the runs of a sweep are sent: each
    gets the traces it gets alone. Workers build the robot from the URDF text they are sent, so a robot.urdf
    path they cannot read (another machine's checkout) changes nothing."""
    from safeqp_cli.robot import load_robot

    base = _relaxed_config()
    scenarios = search_scenarios(base, workers=1).scenarios
    configs = (base, with_overrides(base, "simulation", dt=0.001))
    urdf = load_robot(base.robot).urdf
    elsewhere = [with_overrides(c, "robot", urdf="/nowhere/myrobot.urdf") for c in configs]
    blocks = [("with", [i]) for i in range(len(scenarios))]
    executor = Executor("dask", scheduler=cluster.scheduler_address)
    sent = [map_tasks(simulate_task, c, blocks, executor, context=scenarios, urdf=urdf) for c in elsewhere]
    remote = list(zip(*sent))  # consumed in turn, so both runs have tasks in flight together
    assert [next(results, None) for results in sent] == [None, None]  # both ended: their clients closed
    for run, config in enumerate(configs):
        local = list(map_tasks(simulate_task, config, blocks, 1, context=scenarios))
        assert len(local) == len(remote) == len(scenarios)
        for (got,), (want,) in zip((pair[run] for pair in remote), local):
            assert got[:2] == want[:2]
            for name in FIELD_NAMES:
                assert got[2].arrays[name].tobytes() == want[2].arrays[name].tobytes(), name
    assert remote[0][0][0][2].samples != remote[0][1][0][2].samples  # dt 2 ms and 1 ms
