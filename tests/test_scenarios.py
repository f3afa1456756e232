"""The randomized scenario search (docs/method.md, Scenario search): per-try streams, draws, obstacle placement, order,
and scenarios of several obstacles (scenarios.obstacles).

The search logic is tested with a relaxed success test on 0.2 s simulations so that a try costs
about 10 ms; one real search (the paper's 5 s success test) runs once for the module.
"""

from __future__ import annotations

import re
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from safeqp_cli import Config, Scenario, simulate
from safeqp_cli.cli import app
from safeqp_cli.config import (
    OMITTED_AT_DEFAULT,
    ConfigError,
    ContactForceConfig,
    ImpactEnergyConfig,
    ScenariosConfig,
    SpeedBarrierConfig,
    load_config,
    with_overrides,
)
from safeqp_cli.obstacles import path_position
from safeqp_cli.robot import end_effector_position, wire_points
from safeqp_cli.scenarios import (
    ScenarioSet,
    TryResult,
    draw_goal,
    draw_placements,
    draw_start,
    draw_try,
    evaluate_tries,
    evaluate_try,
    explicit_scenarios,
    search_scenarios,
    try_generator,
)
from safeqp_cli.store import read_scenarios, write_scenarios
from safeqp_cli.store.scenario_files import content_hash

#: The shipped configs and data tables.
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"

SEED = 20240611
#: A seed whose first tries under the paper's success test are rejected and try 6 is accepted (found
#: once by scanning): the real search below costs about 7 free 5 s simulations.
REAL_SEARCH_SEED = 20240617
#: Distance from the obstacle to the wire, which is 0 up to rounding [m].
ON_WIRE_TOL = 1e-12
#: Relaxed success test on 0.2 s simulations: the end-effector has moved little, so a start within
#: MIXED_TOLERANCE of its goal is accepted; about half the tries pass.
SHORT = 0.2
MIXED_TOLERANCE = 2.8  # [m]


def _relaxed(tolerance: float, seed: int = SEED, **scenarios) -> Config:
    config = with_overrides(Config(), "simulation", duration=SHORT)
    return with_overrides(config, "scenarios", seed=seed, success_tolerance=tolerance, success_velocity=1e3,
                          **scenarios)


def _distance_to_segment(point, a, b) -> float:
    ab = b - a
    s = np.clip((point - a) @ ab / (ab @ ab), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + s * ab)))


def _assert_placed_on_wire(robot, config, scenario, times, links, positions):
    """Obstacle j of a generated scenario is the point at (times[j], links[j], positions[j]) of its free
    motion's wire, and the obstacles of a scenario have samples, and links while the range lasts, of their own."""
    dt = config.simulation.dt
    samples = [int(round(t / dt)) for t in times]
    assert len(scenario.obstacles) == len(times) == len(links) == len(positions) == config.scenarios.obstacles
    lo, hi = config.scenarios.obstacle_links
    assert len(set(samples)) == len(samples)
    assert len(set(links)) == min(len(links), hi - lo + 1)
    free = simulate(config, Scenario(scenario.q0, scenario.goal), with_constraints=False, robot=robot)
    data = robot.create_data()
    for obstacle, t, sample, link, s in zip(scenario.obstacles, times, samples, links, positions):
        assert t == sample * dt
        assert 0 <= sample < config.simulation.samples
        assert lo <= link <= hi and link == int(link)
        assert 0.0 <= s <= 1.0
        p = wire_points(robot, data, free.q[sample])
        a, b = p[int(link) - 1], p[int(link)]
        np.testing.assert_allclose(obstacle, a + s * (b - a), rtol=0, atol=ON_WIRE_TOL)
        assert _distance_to_segment(obstacle, a, b) <= ON_WIRE_TOL
    return free


def _assert_same_arrays(a: ScenarioSet, b: ScenarioSet) -> None:
    """The datasets of two scenario sets: the same names, shapes, dtypes and bytes."""
    x, y = a.arrays(), b.arrays()
    assert sorted(x) == sorted(y)
    for name in x:
        assert (x[name].dtype, x[name].shape) == (y[name].dtype, y[name].shape), name
        assert x[name].tobytes() == y[name].tobytes(), name


# ----------------------------------------------------------------------------- random streams


def test_try_streams_do_not_depend_on_order():
    forward = [try_generator(SEED, i).random(5) for i in range(8)]
    backward = [try_generator(SEED, i).random(5) for i in reversed(range(8))][::-1]
    for a, b in zip(forward, backward):
        assert a.tobytes() == b.tobytes()
    assert len({a.tobytes() for a in forward}) == 8  # every try has its own stream
    # docs/method.md, Scenario search: try i draws from SeedSequence(seed, spawn_key=(i,)).
    children = np.random.SeedSequence(SEED).spawn(8)
    for child, a in zip(children, forward):
        assert np.random.default_rng(child).random(5).tobytes() == a.tobytes()
    other = try_generator(SEED + 1, 3).random(5)
    assert other.tobytes() != forward[3].tobytes()


def test_draw_goal_satisfies_the_acceptance_rules():
    sc = Config().scenarios
    rng = np.random.default_rng(SEED)
    goals = np.array([draw_goal(rng, sc) for _ in range(3000)])
    xy = np.linalg.norm(goals[:, :2], axis=1)
    radius = np.linalg.norm(goals, axis=1)
    assert np.all(xy > 1.0)
    assert np.all((radius > 1.5) & (radius < 2.5))
    assert np.all((goals[:, 2] >= 0.0) & (goals[:, 2] <= 2.5))
    assert np.all(np.abs(goals[:, :2]) <= 2.5)
    # Not degenerate: every quadrant, low and high goals, the whole radius band.
    assert {(bool(x > 0), bool(y > 0)) for x, y in goals[:, :2]} == \
        {(a, b) for a in (True, False) for b in (True, False)}
    assert goals[:, 2].min() < 0.1 and goals[:, 2].max() > 2.0
    assert radius.min() < 1.55 and radius.max() > 2.45


def test_draw_start_satisfies_the_acceptance_rules(robot, data):
    sc = Config().scenarios
    rng = np.random.default_rng(SEED)
    for _ in range(300):
        goal = draw_goal(rng, sc)
        q0 = draw_start(rng, sc, robot, data, goal)
        assert q0.shape == (6,) and np.all(np.abs(q0) <= np.pi)
        ee = wire_points(robot, data, q0)[-1]
        assert np.linalg.norm(ee[:2]) > 1.0
        assert np.linalg.norm(ee - goal) >= 2.0


# ----------------------------------------------------------------------------- one try


def test_evaluate_try_places_the_obstacle_on_the_free_wire(robot):
    config = _relaxed(tolerance=100.0)
    for index in range(4):
        result = evaluate_try(config, robot, None, index)
        assert result.index == index and result.accepted
        _assert_placed_on_wire(robot, config, result.scenario, result.contact_time, result.contact_link,
                               result.contact_s)
        # Goal and start are the try's own stream's first draws.
        rng = try_generator(SEED, index)
        goal = draw_goal(rng, config.scenarios)
        q0 = draw_start(rng, config.scenarios, robot, robot.create_data(), goal)
        assert result.scenario.goal.tobytes() == goal.tobytes()
        assert result.scenario.q0.tobytes() == q0.tobytes()
        again = evaluate_try(config, robot, None, index)
        assert again.scenario.obstacles.tobytes() == result.scenario.obstacles.tobytes()


def test_evaluate_try_rejects_a_free_motion_that_misses_the_goal(robot):
    result = evaluate_try(_relaxed(tolerance=1e-6), robot, None, 0)
    assert not result.accepted and result.scenario is None
    assert result.contact_time == result.contact_link == result.contact_s == ()


# ----------------------------------------------------------------------------- the search


@pytest.fixture(scope="module")
def mixed_search(robot):
    """A relaxed search for 3 scenarios, and every try up to the last one evaluated one by one."""
    config = _relaxed(MIXED_TOLERANCE, count=3)
    calls = []
    sset = search_scenarios(config, workers=1, on_try=lambda r, n: calls.append((r.index, r.accepted, n)))
    singles = [evaluate_try(config, robot, None, i) for i in range(sset.tries)]
    return config, sset, calls, singles


def test_search_returns_the_first_accepted_tries_in_order(mixed_search):
    config, sset, calls, singles = mixed_search
    accepted = [r for r in singles if r.accepted]
    assert sset.tries > 3, "the relaxed success test should reject some tries"
    assert len(accepted) == 3 and singles[-1].accepted  # the search stops at the 3rd acceptance
    assert sset.accepted == 3 and sset.seed == SEED
    for got, want in zip(sset.scenarios, accepted):
        for name in ("q0", "goal", "obstacles"):
            assert getattr(got, name).tobytes() == getattr(want.scenario, name).tobytes()
    for name in ("contact_time", "contact_link", "contact_s"):  # one obstacle per scenario: (N,)
        assert getattr(sset, name).shape == (3,)
        np.testing.assert_array_equal(getattr(sset, name), [getattr(r, name)[0] for r in accepted])
    # on_try sees every try once, in order, with the running count of acceptances.
    running = np.cumsum([r.accepted for r in singles]).tolist()
    assert calls == [(i, r.accepted, n) for i, (r, n) in enumerate(zip(singles, running))]


def test_search_with_two_workers_is_identical(mixed_search):
    config, sset, calls, _ = mixed_search
    calls2 = []
    sset2 = search_scenarios(config, workers=2, on_try=lambda r, n: calls2.append((r.index, r.accepted, n)))
    assert sset2.tries == sset.tries and calls2 == calls
    _assert_same_arrays(sset, sset2)


@pytest.mark.parametrize("per_task", [1, 7])
def test_search_does_not_depend_on_the_tries_per_task(mixed_search, monkeypatch, per_task):
    """Tasks of 1 or 7 tries instead of 32 (lockstep batches of other sizes, other block edges):
    the same tries, in the same order, with the same scenarios."""
    import safeqp_cli.scenarios as scenarios

    config, sset, calls, _ = mixed_search
    monkeypatch.setattr(scenarios, "TRIES_PER_TASK", per_task)
    again = []
    other = search_scenarios(config, workers=1, on_try=lambda r, n: again.append((r.index, r.accepted, n)))
    assert other.tries == sset.tries and again == calls
    _assert_same_arrays(other, sset)


def test_evaluate_tries_of_no_try(robot):
    assert evaluate_tries(Config(), robot, None, range(3, 3)) == []


def test_search_checkpoints_and_resumes_to_the_same_set(mixed_search):
    """Every checkpoint is the search so far; resuming from any of them ends with the uninterrupted set."""
    config, sset, calls, singles = mixed_search
    snapshots = []
    again = search_scenarios(config, workers=1, on_checkpoint=snapshots.append)
    accepted_at = [i + 1 for i, r in enumerate(singles) if r.accepted][:-1]  # the last acceptance ends the search
    assert [snap.tries for snap in snapshots] == accepted_at  # after every accepted try (fewer than 64 tries)
    assert [snap.accepted for snap in snapshots] == list(range(1, len(accepted_at) + 1))
    assert not any(snap.complete for snap in snapshots) and again.complete
    for snap in snapshots + [ScenarioSet([], SEED, 0, complete=False)]:
        seen = []
        resumed = search_scenarios(config, workers=1, resume_from=snap, on_try=lambda r, n: seen.append(r.index))
        assert seen == list(range(snap.tries, sset.tries))  # only the tries not yet evaluated
        assert (resumed.tries, resumed.accepted, resumed.complete) == (sset.tries, sset.accepted, True)
        _assert_same_arrays(resumed, sset)


def test_search_checkpoints_every_64_tries_without_acceptance(monkeypatch):
    import safeqp_cli.scenarios as scenarios

    monkeypatch.setattr(
        scenarios, "evaluate_tries", lambda config, robot, context, indices: [TryResult(i, None) for i in indices]
    )
    config = _relaxed(tolerance=1e-6, count=1, max_tries=130)
    snapshots = []
    with pytest.raises(RuntimeError, match="max_tries = 130"):
        search_scenarios(config, on_checkpoint=snapshots.append)
    assert [(s.tries, s.accepted) for s in snapshots] == [(64, 0), (128, 0)]


def test_search_gives_up_after_max_tries():
    config = _relaxed(tolerance=1e-6, count=1, max_tries=3)
    seen = []
    with pytest.raises(RuntimeError, match=r"only 0 of 1 scenarios after scenarios.max_tries = 3 tries"):
        search_scenarios(config, on_try=lambda r, n: seen.append(r.index))
    assert seen == [0, 1, 2]


# ----------------------------------------------------------------------------- reproducibility (CLI)


def _find(tmp_path, config_path, name: str, *args: str):
    out = tmp_path / name
    result = CliRunner().invoke(app, ["find-scenarios", str(config_path), "--out", str(out), *args])
    assert result.exit_code == 0, result.output
    return out


def test_same_seed_same_scenarios_other_seed_other_ones(tmp_path, write_config, h5_dump, assert_same_datasets):
    cfg = write_config(tmp_path / "search.yaml", duration=SHORT, count=2, seed=SEED,
                       success_tolerance=MIXED_TOLERANCE, success_velocity=1e3)
    a = _find(tmp_path, cfg, "a.h5", "-j", "1")
    b = _find(tmp_path, cfg, "b.h5", "-j", "2")  # the worker count does not matter either
    c = _find(tmp_path, cfg, "c.h5", "-j", "1", "--seed", str(SEED + 1))
    (da, aa), (db, ab), (dc, ac) = h5_dump(a), h5_dump(b), h5_dump(c)
    assert_same_datasets(da, db)
    for key in ("seed", "tries", "accepted", "content_sha256"):
        assert aa["/"][key] == ab["/"][key], key
    assert sorted(da) == sorted(dc)
    for name in ("scenarios/q0", "scenarios/goal", "scenarios/obstacles"):
        assert da[name].shape == dc[name].shape
        assert not np.any(da[name] == dc[name]), name
    assert ac["/"]["content_sha256"] != aa["/"]["content_sha256"]
    assert ac["/"]["seed"] == SEED + 1


def test_two_obstacle_search_runs_and_is_analysed(tmp_path, write_config):
    """find-scenarios with scenarios.obstacles = 2 -> run -> analyze: the (N, 2) placements travel into the run file."""
    cfg = write_config(tmp_path / "pairs.yaml", duration=SHORT, count=2, seed=SEED, obstacles=2,
                       success_tolerance=MIXED_TOLERANCE, success_velocity=1e3)
    scenarios = _find(tmp_path, cfg, "s.h5", "-j", "1")
    run, runner = tmp_path / "run.h5", CliRunner()
    result = runner.invoke(app, ["run", "-s", str(scenarios), "-o", str(run), "-j", "1"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["analyze", str(run), "-o", str(tmp_path / "analysis")])
    assert result.exit_code == 0, result.output
    with h5py.File(scenarios) as s, h5py.File(run) as r:
        assert s["scenarios/contact_link"].shape == (2, 2) and s["scenarios/obstacles"].shape == (2, 2, 3)
        assert r["scenarios/contact_time"][()].tobytes() == s["scenarios/contact_time"][()].tobytes()
        samples = r["with/s001/t"].shape[0]
        assert samples == with_overrides(Config(), "simulation", duration=SHORT).simulation.samples
        assert r["with/s001/approach_energy"].shape == (samples, 2)
    assert (tmp_path / "analysis" / "tables.json").is_file()


# ----------------------------------------------------------------------------- one real search


@pytest.fixture(scope="module")
def real_search(tmp_path_factory):
    """``find-scenarios --count 1`` with the paper's success test (5 s free motion, 1 cm, 1 cm/s)."""
    folder = tmp_path_factory.mktemp("real_search")
    cfg = folder / "paper_search.yaml"
    cfg.write_text(f"scenarios:\n  seed: {REAL_SEARCH_SEED}\n")
    out = folder / "scenarios.h5"
    result = CliRunner().invoke(app, ["find-scenarios", str(cfg), "-o", str(out), "--count", "1", "-j", "1"])
    assert result.exit_code == 0, result.output
    return load_config(cfg), out, result.output


def test_real_search_file(real_search):
    config, out, output = real_search
    with h5py.File(out) as f:
        tries, accepted, seed = int(f.attrs["tries"]), int(f.attrs["accepted"]), int(f.attrs["seed"])
        assert set(f["scenarios"]) == {"q0", "goal", "obstacles", "contact_time", "contact_link", "contact_s"}
    assert (accepted, seed) == (1, REAL_SEARCH_SEED)
    assert tries > 1, "this seed's first tries are rejected"
    assert f"1 scenarios from {tries} tries" in output


def test_real_search_scenario_reaches_its_goal_and_meets_its_obstacle(real_search, robot):
    config, out, _ = real_search
    sset, stored, _ = read_scenarios(out)
    assert stored.scenarios.count == 1 and stored.simulation.duration == 5.0
    # The accepted scenario is the last try, reproduced on its own.
    result = evaluate_try(stored, robot, None, sset.tries - 1)
    assert result.accepted
    (scenario,) = sset.scenarios
    for name in ("q0", "goal", "obstacles"):
        assert getattr(result.scenario, name).tobytes() == getattr(scenario, name).tobytes()
    assert (result.contact_time, result.contact_link, result.contact_s) == (
        (sset.contact_time[0],), (sset.contact_link[0],), (sset.contact_s[0],))
    free = _assert_placed_on_wire(robot, stored, scenario, result.contact_time, result.contact_link, result.contact_s)
    # docs/method.md, Scenario search: the success test, checked on the trace itself.
    assert np.all(free.goal_error[-10:] <= 0.01) and np.all(free.goal_velocity[-10:] <= 0.01)
    ee0 = end_effector_position(robot, robot.create_data(), scenario.q0)
    assert np.linalg.norm(ee0[:2]) > 1.0 and np.linalg.norm(ee0 - scenario.goal) >= 2.0


# ----------------------------------------------------------------------------- one obstacle: as before the option

#: (sample, link, s) of tries 0-3 of ``_relaxed(tolerance=100.0)`` (every try accepted), printed by the search
#: of main at commit 47adfd1, before scenarios.obstacles existed (evaluate_try(config, robot, None, i) for
#: i in 0..3, contact_time / dt, contact_link, repr(contact_s)).
MAIN_PLACEMENTS = ((41, 5, 0.1792898863003317), (98, 2, 0.5290139684941971),
                   (76, 4, 0.7600821591848865), (91, 3, 0.38573762017834623))


def _main_placement(config, robot, index: int) -> tuple[np.ndarray, float, int, float]:
    """Obstacle (1, 3) [m], contact time [s], link and s of accepted try ``index`` as main (47adfd1) placed it:
    its ``evaluate_tries`` placement code, verbatim, after the try's goal and start draws."""
    sc, data = config.scenarios, robot.create_data()
    rng, free_scenario = draw_try(config, robot, data, index)
    free = simulate(config, free_scenario, with_constraints=False, robot=robot)
    sample = int(rng.integers(0, free.samples))
    link = int(rng.integers(sc.obstacle_links[0], sc.obstacle_links[1] + 1))
    s = float(rng.random())
    points = wire_points(robot, data, free.q[sample])
    obstacle = points[link - 1] + s * (points[link] - points[link - 1])
    return obstacle[None, :], sample * config.simulation.dt, link, s


def test_one_obstacle_is_placed_as_before_the_option(robot):
    config = _relaxed(tolerance=100.0)
    assert config.scenarios.obstacles == 1  # the default
    for index, (sample, link, s) in enumerate(MAIN_PLACEMENTS):
        result = evaluate_try(config, robot, None, index)
        assert (result.contact_time, result.contact_link, result.contact_s) == (
            (sample * config.simulation.dt,), (link,), (s,))


def test_one_obstacle_search_and_file_are_as_before_the_option(mixed_search, robot, tmp_path):
    """K = 1: main's placement of every accepted try, main's ScenarioSet arrays ((N,) contact arrays, as
    main built them), and main's config text, hence main's content hash."""
    config, sset, _, singles = mixed_search
    placed = [_main_placement(config, robot, r.index) for r in singles if r.accepted]
    for scenario, (obstacle, *_) in zip(sset.scenarios, placed, strict=True):
        assert scenario.obstacles.tobytes() == obstacle.tobytes()
    times, links, positions = zip(*(p[1:] for p in placed))
    main_arrays = {**{name: sset.arrays()[name] for name in ("q0", "goal")},
                   "obstacles": np.array([p[0] for p in placed]), "contact_time": np.array(times),
                   "contact_link": np.array(links, dtype=float), "contact_s": np.array(positions)}
    got = sset.arrays()
    assert sorted(got) == sorted(main_arrays)
    for name, want in main_arrays.items():
        assert (got[name].dtype, got[name].shape) == (want.dtype, want.shape), name
        assert got[name].tobytes() == want.tobytes(), name
    # main's Config.to_yaml: the dump of every key, which had no scenarios.obstacles (nor the later keys left
    # out at their default: robot.locked_joints, controller.tasks, robot.radii, the human's and the limits' keys).
    dump = config.model_dump(mode="json")
    for section, key in OMITTED_AT_DEFAULT:
        dump[section].pop(key)
    main_text = yaml.safe_dump(dump, sort_keys=False)
    assert config.to_yaml() == main_text
    digest = write_scenarios(tmp_path / "s.h5", sset, config)
    assert digest == content_hash(main_arrays, main_text)
    back, _, read_digest = read_scenarios(tmp_path / "s.h5")
    assert read_digest == digest and back.contact_link.shape == (3,)


# ----------------------------------------------------------------------------- several obstacles


@pytest.fixture(scope="module")
def pair_search(mixed_search):
    """The mixed search with two obstacles per scenario, and its checkpoints."""
    config = with_overrides(mixed_search[0], "scenarios", obstacles=2)
    snapshots = []
    return config, search_scenarios(config, workers=1, on_checkpoint=snapshots.append), snapshots


def test_draw_placements_follows_the_rule():
    """Samples of their own; links of their own until the range is used up, then any of it; obstacle 0 as K = 1."""
    sc = ScenariosConfig(obstacle_links=(2, 3), obstacles=4)
    orders = set()
    for seed in range(300):
        placements = draw_placements(np.random.default_rng(seed), sc, samples=4)
        samples, links, positions = zip(*placements)
        assert sorted(samples) == [0, 1, 2, 3]  # K = samples: every sample once
        assert sorted(links[:2]) == [2, 3] and set(links[2:]) <= {2, 3}
        assert all(0.0 <= s < 1.0 for s in positions)
        orders.add(samples)
        one = draw_placements(np.random.default_rng(seed), ScenariosConfig(obstacle_links=(2, 3)), samples=4)
        assert one == placements[:1]  # obstacle 0 takes the draws of a one-obstacle search
    assert len(orders) == 24  # every order of the 4 samples is drawn: uniform among the unused ones


def test_two_obstacles_lie_on_the_free_wire_at_their_samples(pair_search, mixed_search, robot):
    config, sset, _ = pair_search
    _, single, _, _ = mixed_search
    # The placement draws come after the success test: the same tries are accepted, and obstacle 0 is K = 1's.
    assert (sset.tries, sset.accepted) == (single.tries, 3)
    arrays = sset.arrays()
    assert arrays["obstacles"].shape == (3, 2, 3)
    for name in ("contact_time", "contact_link", "contact_s"):
        assert arrays[name].shape == (3, 2), name
        assert arrays[name][:, 0].tobytes() == single.arrays()[name].tobytes(), name
    for i, scenario in enumerate(sset.scenarios):
        assert scenario.obstacles[0].tobytes() == single.scenarios[i].obstacles[0].tobytes()
        assert scenario.obstacles.shape == (2, 3)
        _assert_placed_on_wire(robot, config, scenario, sset.contact_time[i], sset.contact_link[i], sset.contact_s[i])


def test_two_obstacle_search_resumes_to_the_same_set(pair_search, tmp_path):
    """From every checkpoint, as handed over and as written to and read from a scenarios file."""
    config, sset, snapshots = pair_search
    assert [snap.accepted for snap in snapshots] == [1, 2]
    for snap in snapshots + [ScenarioSet([], SEED, 0, complete=False)]:
        write_scenarios(tmp_path / "checkpoint.h5", snap, config)
        stored, _, _ = read_scenarios(tmp_path / "checkpoint.h5")
        if snap.accepted:
            assert stored.contact_link.shape == (snap.accepted, 2)
        for start in (snap, stored):
            resumed = search_scenarios(config, workers=1, resume_from=start)
            assert (resumed.tries, resumed.complete) == (sset.tries, True)
            _assert_same_arrays(resumed, sset)


def test_resume_with_another_obstacle_count_is_refused(pair_search, mixed_search):
    config, _, snapshots = pair_search
    with pytest.raises(ConfigError, match="places 2 obstacles per scenario, scenarios.obstacles = 1"):
        search_scenarios(mixed_search[0], resume_from=snapshots[0])


def test_obstacles_must_fit_the_samples():
    """One sample per obstacle: at most duration / dt + 1 obstacles; the error names the key."""
    short = with_overrides(Config(), "simulation", duration=0.004)  # samples at 0, 2, 4 ms
    assert with_overrides(short, "scenarios", obstacles=3).scenarios.obstacles == 3
    with pytest.raises(ConfigError, match=r"scenarios\.obstacles = 4 exceeds the 3 samples of a try"):
        with_overrides(short, "scenarios", obstacles=4)
    with pytest.raises(ConfigError, match=r"scenarios\.obstacles: Input should be greater than or equal to 1"):
        with_overrides(short, "scenarios", obstacles=0)
    # The option is stored once it is used.
    assert yaml.safe_load(with_overrides(short, "scenarios", obstacles=2).to_yaml())["scenarios"]["obstacles"] == 2


def test_two_obstacle_scenario_under_every_constraint_type(pair_search, robot):
    """A scenario of the K = 2 search, simulated with the three constraint types, their non-default options
    and the torque limit in the QP: per-obstacle records of shape (S, 2), and rows for both obstacles."""
    config, sset, _ = pair_search
    config = with_overrides(config, "constraints", torque_limit="qp", safety=(
        ImpactEnergyConfig(per_link=True, predict=True),
        ContactForceConfig(activation_distance=0.002, pose="both"),
        SpeedBarrierConfig(),
    ))
    trace = simulate(config, sset.scenarios[0], with_constraints=True, robot=robot)
    assert trace.status == "completed"
    samples, links = config.simulation.samples, robot.n_links
    for spec in trace.fields:
        if spec.shape == "(S, K)":
            assert trace[spec.name].shape == (samples, 2), spec.name
    assert trace.contact_force.shape == (samples, 2, links)
    assert {"approach_energy", "barrier_margin"} <= {f.name for f in trace.fields if f.shape == "(S, K)"}
    # The predicted per-link impact rows and the barrier rows: at most one per link and obstacle, so
    # 2 L rows take every link of both obstacles; the barrier measures a margin for both.
    assert trace.impact_rows.max() == 2 * links and trace.barrier_rows.max() == 2 * links
    assert np.isfinite(trace.barrier_margin).all(axis=1).any()
    # Contact-force rows near each obstacle (links within r_phi + activation_distance of it).
    for k in range(2):
        near = np.isfinite(trace.contact_distance[:, k]).any(axis=1)
        assert near.any() and np.all(trace.force_rows[near] > 0), k
    assert np.array_equal(trace.qp_rows, trace.impact_rows + trace.force_rows + trace.barrier_rows)


def test_starts_are_drawn_inside_the_urdfs_position_limits(tmp_path):
    """start_bounds: the URDF's limits cut to +-joint_range; unusable limits (lower >= upper) take the range;
    limits entirely beyond the range bound the draw alone; the paper robot's +-1000 give the paper's +-pi."""
    from safeqp_cli.config import DEFAULT_URDF, RobotConfig
    from safeqp_cli.robot import load_robot
    from safeqp_cli.scenarios import draw_start, start_bounds

    paper = load_robot(RobotConfig())
    lo, hi = start_bounds(paper, np.pi)
    assert lo.tolist() == [-np.pi] * 6 and hi.tolist() == [np.pi] * 6
    limits = ['lower="-0.5" upper="0.25"', 'lower="0" upper="0"', 'lower="4" upper="5"']
    text = Path(DEFAULT_URDF).read_text()
    for new in limits:  # joints 1-3 get these; 4-6 keep +-1000
        text = text.replace('lower="-1000" upper="1000"', new, 1)
    (tmp_path / "limited.urdf").write_text(text)
    robot = load_robot(RobotConfig(urdf=tmp_path / "limited.urdf"))
    lo, hi = start_bounds(robot, np.pi)
    assert lo.tolist() == [-0.5, -np.pi, 4.0, -np.pi, -np.pi, -np.pi]
    assert hi.tolist() == [0.25, np.pi, 5.0, np.pi, np.pi, np.pi]
    sc = Config().scenarios.model_copy(update={"start_min_xy": 0.0, "start_goal_distance": 0.0})
    rng, data = np.random.default_rng(3), robot.create_data()
    starts = np.array([draw_start(rng, sc, robot, data, np.zeros(3)) for _ in range(200)])
    assert np.all(starts >= lo) and np.all(starts <= hi)
    assert starts[:, 0].min() < -0.4 and starts[:, 0].max() > 0.15  # the whole interval is drawn, not a corner
    # the paper robot draws exactly as rng.uniform(-pi, pi, 6) did
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    assert draw_start(a, sc, paper, paper.create_data(), np.zeros(3)).tobytes() == b.uniform(-np.pi, np.pi, 6).tobytes()


def test_a_capsule_robots_obstacle_sits_on_the_link_surface_the_free_motion_passes():
    """With radii > 0 the search puts each obstacle at its placement's axis point plus the link's radius, in a
    direction perpendicular to the link: at the placement's sample the obstacle touches the capsule's surface."""
    from safeqp_cli.geometry import closest_points
    from safeqp_cli.robot import load_robot, wire_points
    from safeqp_cli.scenarios import evaluate_tries, surface_direction

    rng = np.random.default_rng(0)
    edge = np.array([0.3, -0.2, 0.9])
    for _ in range(20):
        u = surface_direction(rng, edge)
        assert np.isclose(np.linalg.norm(u), 1.0, atol=1e-12) and abs(u @ edge) < 1e-12
    config = load_config(Path(__file__).resolve().parent.parent / "configs" / "ur5.yaml")
    robot = load_robot(config.robot)
    accepted = [r for r in evaluate_tries(config, robot, None, range(6)) if r.scenario is not None]
    assert accepted
    for result in accepted:
        sample = round(result.contact_time[0] / config.simulation.dt)
        q = simulate(config, Scenario(result.scenario.q0, result.scenario.goal), with_constraints=False,
                     robot=robot).q[sample]
        _, distances = closest_points(wire_points(robot, robot.create_data(), q), result.scenario.obstacles[0])
        link = result.contact_link[0] - 1
        assert np.isclose(distances[link], robot.radii[link], atol=1e-9)  # on the surface: capsule distance 0


@pytest.mark.parametrize("walk", ["stop", "through"])
def test_walking_humans_are_the_same_placements_with_paths(mixed_search, walk, tmp_path):
    """scenarios.human_speed draws nothing: the search accepts the same tries with the same obstacle points, and
    each obstacle walks horizontally toward the base at that speed, at its point when the free motion passes there
    (stop: standing from then on; through: walking on); the file stores the paths and reads them back."""
    config, sset, _, _ = mixed_search
    walking = with_overrides(config, "scenarios", human_speed=1.6, human_walk=walk)
    moved = search_scenarios(walking, workers=1)
    assert moved.tries == sset.tries
    duration = walking.simulation.duration
    for got, want, t_star in zip(moved.scenarios, sset.scenarios, np.ravel(sset.contact_time)):
        for name in ("q0", "goal", "obstacles"):
            assert getattr(got, name).tobytes() == getattr(want, name).tobytes()
        assert got.moving and not want.moving
        (path,) = got.obstacle_paths()
        point = got.obstacles[0]
        at, velocity = path_position(path, t_star)
        assert np.allclose(at, point, rtol=0, atol=1e-12)
        early = path_position(path, 0.0)[1]
        assert np.allclose(np.linalg.norm(early), 1.6, rtol=1e-12) and early[2] == 0.0
        assert np.dot(early[:2], -point[:2]) > 0  # toward the base
        if walk == "stop":
            assert not velocity.any() and np.allclose(path_position(path, duration)[0], point, rtol=0, atol=1e-12)
        else:
            assert np.allclose(velocity, early, rtol=0, atol=1e-12)
    out = tmp_path / "walking.h5"
    write_scenarios(out, moved, walking)
    back, _, _ = read_scenarios(out)
    for got, want in zip(back.scenarios, moved.scenarios):
        assert np.array_equal(got.paths, want.paths)


def test_explicit_velocities_and_paths_become_waypoints(tmp_path):
    """An explicit scenario's constant velocity is the path from its centre at t = 0 to the end; given waypoints
    are kept as given, [] for an obstacle at rest; mismatched counts and decreasing times are errors."""
    q0, goal = [0.0] * 6, [1.0, 1.0, 1.0]
    text = yaml.safe_dump({"simulation": {"duration": 1.0}, "scenarios": {"explicit": [
        {"q0": q0, "goal": goal, "obstacles": [[1, 0, 1]], "velocities": [[-0.5, 0, 0]]},
        {"q0": q0, "goal": goal, "obstacles": [[1, 0, 1], [0, 1, 1]], "paths": [[[0, 1, 0, 1], [0.5, 0.5, 0, 1]], []]},
    ]}})
    (tmp_path / "moving.yaml").write_text(text)
    config = load_config(tmp_path / "moving.yaml")
    first, second = explicit_scenarios(config).scenarios
    assert np.allclose(path_position(first.obstacle_paths()[0], 1.0)[0], [0.5, 0, 1], rtol=0, atol=1e-15)
    assert np.allclose(path_position(second.obstacle_paths()[0], 0.25)[0], [0.75, 0, 1], rtol=0, atol=1e-15)
    assert second.obstacle_paths()[1] is None
    # Where the walks end: the config's duration for a constant velocity, the last waypoint for given ones; none
    # for an obstacle at rest or one that stands from its last waypoint on.
    standing = Scenario(q0, goal, [[1, 0, 1]], paths=[[[0, 1, 0, 1], [0.5, 0.5, 0, 1], [1.0, 0.5, 0, 1]]])
    assert (first.walk_end(), second.walk_end(), Scenario(q0, goal, [[1, 0, 1]]).walk_end(), standing.walk_end()) == \
        (1.0, 0.5, None, None)
    bad = {"q0": q0, "goal": goal, "obstacles": [[1, 0, 1]]}
    for extra, message in (({"velocities": [[0, 0, 0], [0, 0, 0]]}, "velocities: 2 given for 1 obstacles"),
                           ({"paths": [[[0.5, 0, 0, 0], [0.5, 1, 0, 0]]]}, "paths.0: waypoint times must increase")):
        (tmp_path / "bad.yaml").write_text(yaml.safe_dump({"scenarios": {"explicit": [{**bad, **extra}]}}))
        with pytest.raises(ConfigError, match=message):
            load_config(tmp_path / "bad.yaml")


def test_start_free_rejects_exactly_the_tries_whose_start_touches_an_obstacle(mixed_search, robot):
    """scenarios.start_free keeps an accepted try whose start is clear of its obstacle and rejects it once the
    contact radius r_phi reaches the obstacle from the start pose; the paper's search (start_free false) keeps
    it either way. The obstacle's distance d_0 to the wire at q0 is measured here, r_phi set on either side."""
    from safeqp_cli.geometry import wire_nearest
    from safeqp_cli.robot import wire_points

    config, _, _, singles = mixed_search
    tried = next(r for r in singles if r.accepted)
    points = wire_points(robot, robot.create_data(), tried.scenario.q0)
    nearest = wire_nearest(points, np.zeros_like(points), tried.scenario.obstacles, approach=False)
    gap = min(d for _, d, _ in nearest.links[0])
    assert gap > 0.0
    for start_free in (False, True):
        for radius, clear in ((0.5 * gap, True), (2.0 * gap, False)):
            changed = with_overrides(with_overrides(config, "scenarios", start_free=start_free), "human", radius=radius)
            result = evaluate_try(changed, robot, None, tried.index)
            assert result.accepted == (clear or not start_free), (start_free, radius)
            if result.accepted:
                assert result.scenario.obstacles.tobytes() == tried.scenario.obstacles.tobytes()


def test_a_search_with_a_human_model_rejects_starts_inside_it(mixed_search, robot):
    """With human.model, a try whose start pose touches the placed human is rejected (the robot would start in
    contact); every accepted scenario starts clear of it, and the accepted tries are among the point search's."""
    from safeqp_cli.scenarios import starts_in_contact

    config, sset, _, singles = mixed_search
    standing = config.model_validate({**config.model_dump(), "human": {
        **config.human.model_dump(), "model": yaml.safe_load((CONFIG_DIR / "humans" / "standing.yaml").read_text())}})
    found = search_scenarios(standing, workers=1)
    data = robot.create_data()
    assert not any(starts_in_contact(standing, robot, data, s) for s in found.scenarios)
    point_accepted = [r.scenario.q0.tobytes() for r in singles if r.accepted]
    touching = [r for r in singles if r.accepted and starts_in_contact(standing, robot, data, r.scenario)]
    kept = [s.q0.tobytes() for s in found.scenarios]
    assert all(q in point_accepted for q in kept[: len(point_accepted) - len(touching)])
    assert not any(r.scenario.q0.tobytes() in kept for r in touching)


@pytest.mark.parametrize("kwargs, message", [
    ({"goal": [1.0, 2.0]}, "goal: expected a point x, y, z [m], got 2 value(s)"),
    ({"obstacles": [[1.0, 2.0], [3.0, 4.0]]}, "obstacles: expected (K, 3) points x, y, z [m], got shape (2, 2)"),
    ({"obstacles": [[np.nan, 0.17, 0.15]]}, "obstacles: holds a value that is not a finite number"),
    ({"q0": [0.0, np.inf, 0.0, 0.0, 0.0, 0.0]}, "q0: holds a value that is not a finite number"),
])
def test_a_scenario_of_wrong_shape_or_not_finite_is_refused(kwargs, message):
    """A goal or obstacles of another shape, or a NaN (which would switch an obstacle's rows off), say what is wrong."""
    given = {"q0": [0.0] * 6, "goal": [1.0, 2.0, 3.0], **kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        Scenario(**given)
    assert Scenario([0.0] * 6, [1.0, 2.0, 3.0], [1.0, 2.0, 3.0]).obstacles.shape == (1, 3)  # one point, flat
