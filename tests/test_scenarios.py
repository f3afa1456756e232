"""The randomized scenario search (SPEC section 7): per-try streams, draws, obstacle placement, order.

The search logic is tested with a relaxed success test on 0.2 s simulations so that a try costs
about 10 ms; one real search (the paper's 5 s success test) runs once for the module.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from safeqp_cli import Config, Scenario, simulate
from safeqp_cli.cli import app
from safeqp_cli.config import load_config, with_overrides
from safeqp_cli.robot import end_effector_position, wire_points
from safeqp_cli.scenarios import (
    ScenarioSet,
    TryResult,
    draw_goal,
    draw_start,
    evaluate_tries,
    evaluate_try,
    search_scenarios,
    try_generator,
)
from safeqp_cli.store import read_scenarios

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


def _assert_placed_on_wire(robot, config, result):
    """The obstacle of an accepted try is the point at (contact_time, link, s) of its free motion's wire."""
    dt = config.simulation.dt
    sample = int(round(result.contact_time / dt))
    assert result.contact_time == sample * dt
    assert 0 <= sample < config.simulation.samples
    lo, hi = config.scenarios.obstacle_links
    assert lo <= result.contact_link <= hi
    assert 0.0 <= result.contact_s <= 1.0
    scenario = result.scenario
    free = simulate(config, Scenario(scenario.q0, scenario.goal), with_constraints=False, robot=robot)
    p = wire_points(robot, robot.create_data(), free.q[sample])
    a, b = p[result.contact_link - 1], p[result.contact_link]
    (obstacle,) = scenario.obstacles
    np.testing.assert_allclose(obstacle, a + result.contact_s * (b - a), rtol=0, atol=ON_WIRE_TOL)
    assert _distance_to_segment(obstacle, a, b) <= ON_WIRE_TOL
    return free


# ----------------------------------------------------------------------------- random streams


def test_try_streams_do_not_depend_on_order():
    forward = [try_generator(SEED, i).random(5) for i in range(8)]
    backward = [try_generator(SEED, i).random(5) for i in reversed(range(8))][::-1]
    for a, b in zip(forward, backward):
        assert a.tobytes() == b.tobytes()
    assert len({a.tobytes() for a in forward}) == 8  # every try has its own stream
    # The SPEC's "one SeedSequence child per try (spawn)".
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
    assert {(bool(x > 0), bool(y > 0)) for x, y in goals[:, :2]} == {(a, b) for a in (True, False) for b in (True, False)}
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
        _assert_placed_on_wire(robot, config, result)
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
    assert result.contact_link == 0 and np.isnan(result.contact_time)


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
    np.testing.assert_array_equal(sset.contact_time, [r.contact_time for r in accepted])
    np.testing.assert_array_equal(sset.contact_link, [r.contact_link for r in accepted])
    np.testing.assert_array_equal(sset.contact_s, [r.contact_s for r in accepted])
    # on_try sees every try once, in order, with the running count of acceptances.
    running = np.cumsum([r.accepted for r in singles]).tolist()
    assert calls == [(i, r.accepted, n) for i, (r, n) in enumerate(zip(singles, running))]


def test_search_with_two_workers_is_identical(mixed_search):
    config, sset, calls, _ = mixed_search
    calls2 = []
    sset2 = search_scenarios(config, workers=2, on_try=lambda r, n: calls2.append((r.index, r.accepted, n)))
    assert sset2.tries == sset.tries and calls2 == calls
    a1, a2 = sset.arrays(), sset2.arrays()
    assert sorted(a1) == sorted(a2)
    for name in a1:
        assert a1[name].tobytes() == a2[name].tobytes(), name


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
    for name, values in sset.arrays().items():
        assert other.arrays()[name].tobytes() == values.tobytes(), name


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
        a, b = resumed.arrays(), sset.arrays()
        assert sorted(a) == sorted(b)
        for name in a:
            assert a[name].tobytes() == b[name].tobytes(), name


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
        sset.contact_time[0], sset.contact_link[0], sset.contact_s[0])
    free = _assert_placed_on_wire(robot, stored, result)
    # SPEC section 7 step 3, checked on the trace itself.
    assert np.all(free.goal_error[-10:] <= 0.01) and np.all(free.goal_velocity[-10:] <= 0.01)
    ee0 = end_effector_position(robot, robot.create_data(), scenario.q0)
    assert np.linalg.norm(ee0[:2]) > 1.0 and np.linalg.norm(ee0 - scenario.goal) >= 2.0
