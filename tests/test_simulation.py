"""simulation.py: the time-stepping loop end to end (docs/method.md: rows, contact, time stepping, scenario search)
and the trace it records.

Whole simulations are expensive (~0.2 s free, ~1.1 s constrained for 5 s): the paper-scenario runs are
module-scoped fixtures shared by the tests that read them.
"""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli import TRACE_FIELDS, Config, Scenario, simulate
from safeqp_cli.simulation import simulate_many
from safeqp_cli import load_robot
from safeqp_cli.config import (
    ConstraintsConfig,
    ContactForceConfig,
    ImpactEnergyConfig,
    RobotConfig,
    SimulationConfig,
    with_overrides,
)
from safeqp_cli.controller import ImpedanceTask, impedance_torque
from safeqp_cli.human import find_contacts, human_reaction
from safeqp_cli.qp import QPStatus
from safeqp_cli.robot import compute_state, end_effector_position, end_point_terms, wire_points
from safeqp_cli.safety import ConstraintRows, contact_force_rows, impact_energy_rows

Q0 = (1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516)
GOAL = (-1.667532, -0.327314, 0.220748)
# docs/method.md, Scenario search: the obstacle (link 1-based).
OBSTACLE_SAMPLE, OBSTACLE_LINK, OBSTACLE_S = 1000, 4, 0.5
EPS = 0.01
R_PHI = 0.01
GOAL_TOL = 0.01  # docs/method.md, Scenario search: the success test [m]
DYN_TOL = 1e-9  # recomputed M^-1 (tau + tau_e - gamma) vs recorded ddq: same Pinocchio terms, rounding only [rad/s^2]
ROW_TOL = 1e-7  # recorded torque vs recomputed rows: Clarabel feasibility 1e-8 on unit-norm rows, torques ~1e2 N m
# torque vs acceleration formulation over 1 s: QP accuracy (~1e-8), amplified by the dynamics [N m]
FORMULATION_TOL = 1e-5
ROUND_VEL = 1e-12  # approach speed at the root of the rate, zero up to rounding of O(1) products [m/s]
INACTIVE_TOL = 1e-6  # |tau_qp - tau*/(1 + eps)| above this means a row binds [N m]
# Clarabel's polished optimum vs DAQP's of the same rebuilt QP: both exact on the active set up to rounding of
# ~1e2 N m torques through a 6x6 KKT solve [N m]
METRIC_TOL = 1e-8
# Samples at which the recorded controller output is recomputed: the start, the first steps, the moving spring
# end (t < T* = 2.5 s, sample 1250) including the middle of the run and the obstacle's sample, the moment the spring
# end stops, and the settled end.
CONTROLLER_SAMPLES = (0, 1, 2, 417, 999, 1000, 1249, 1250, 1251, 2000, 2500)
#: Tasks added to the end point in the tests of the loop with a task objective (docs/method.md).
TASKS = ({"type": "posture", "stiffness": 30.0, "damping": 1.0}, {"type": "orientation", "weight": 2.0})


@pytest.fixture(scope="module")
def robot_model():
    return load_robot(Config().robot)


@pytest.fixture(scope="module")
def free_run(robot_model):
    """The reference scenario without obstacle (docs/method.md, Scenario search: the success test)."""
    return simulate(Config(), Scenario(Q0, GOAL), with_constraints=False, robot=robot_model)


@pytest.fixture(scope="module")
def obstacle(robot_model, free_run):
    """Obstacle on the free trajectory: the point s = 0.5 of link 4 at sample 1000 (docs/method.md, Scenario search:
    the obstacle)."""
    points = wire_points(robot_model, robot_model.create_data(), free_run.q[OBSTACLE_SAMPLE])
    i = OBSTACLE_LINK - 1
    return points[i] + OBSTACLE_S * (points[i + 1] - points[i])


@pytest.fixture(scope="module")
def constrained_run(robot_model, obstacle):
    return simulate(Config(), Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)


@pytest.fixture(scope="module")
def unconstrained_run(robot_model, obstacle):
    return simulate(Config(), Scenario(Q0, GOAL, obstacle[None]), with_constraints=False, robot=robot_model)


def _expected_shape(spec_shape: str, samples: int, nv: int, k: int, links: int) -> tuple[int, ...]:
    sizes = {"S": samples, "n": nv, "3": 3, "K": k, "L": links}
    return tuple(sizes[part.strip()] for part in spec_shape.strip("()").split(",") if part.strip())


def _assert_trace_layout(trace, samples, k):
    for spec in TRACE_FIELDS:
        assert spec.name in trace.arrays, spec.name
        assert trace[spec.name].shape == _expected_shape(spec.shape, samples, 6, k, 6), spec.name
    assert set(trace.arrays) == {spec.name for spec in TRACE_FIELDS}
    assert trace.qp_status.dtype == np.int8 and trace.qp_rows.dtype == np.int16
    assert trace.contact_degenerate.dtype == np.uint8


def test_free_motion_reaches_its_goal(free_run):
    """The reference scenario without obstacle ends within 1 cm of the goal after 5 s and passes the
    paper's success test (last 10 samples within 1 cm, approaching at most 1 cm/s); 2501 samples at
    t = k dt; every TRACE_FIELDS entry present with its documented shape (K = 0)."""
    trace = free_run
    assert trace.status == "completed" and trace.message == ""
    assert trace.samples == 2501
    np.testing.assert_array_equal(trace.t, np.arange(2501) * 0.002)
    assert np.linalg.norm(trace.ee[-1] - np.array(GOAL)) < GOAL_TOL
    assert trace.goal_error[-1] < GOAL_TOL
    assert np.all(trace.goal_error[-10:] <= GOAL_TOL) and np.all(trace.goal_velocity[-10:] <= 0.01)
    assert trace.goal_reached is True
    _assert_trace_layout(trace, 2501, 0)
    np.testing.assert_allclose(trace.goal_error, np.linalg.norm(trace.ee - np.array(GOAL), axis=1), rtol=0, atol=1e-15)
    assert np.all(trace.qp_rows == 0) and np.all(trace.qp_status == QPStatus.SOLVED)


def test_step_is_the_papers_integration(free_run, robot_model):
    """Recorded samples obey docs/method.md, time stepping bitwise: q_{k+1} = q_k + dt dq_k + dt^2/2 ddq_k, dq_{k+1} =
    dq_k + dt ddq_k; tau = clip(tau_qp, +-320); ddq_k = M^-1 (tau + tau_e - gamma) at the recorded state;
    with no rows tau_qp = tau*/(1 + eps) exactly; the start is at rest at q0."""
    trace, dt = free_run, 0.002
    q, dq, ddq = trace.q, trace.dq, trace.ddq
    np.testing.assert_array_equal(q[0], Q0)
    np.testing.assert_array_equal(dq[0], np.zeros(6))
    np.testing.assert_array_equal(q[1:], q[:-1] + dt * dq[:-1] + 0.5 * dt * dt * ddq[:-1])
    np.testing.assert_array_equal(dq[1:], dq[:-1] + dt * ddq[:-1])
    np.testing.assert_array_equal(trace.tau, np.clip(trace.tau_qp, -320.0, 320.0))
    np.testing.assert_array_equal(trace.tau_qp, trace.tau_des / (1 + EPS))
    data = robot_model.create_data()
    for k in range(0, 2501, 125):
        state = compute_state(robot_model, data, q[k], dq[k])
        expected = state.mass_matrix_inv @ (trace.tau[k] + trace.tau_contact[k] - state.gamma)
        np.testing.assert_allclose(ddq[k], expected, rtol=0, atol=DYN_TOL)
        np.testing.assert_allclose(trace.ee[k], state.points[-1], rtol=0, atol=0)


@pytest.mark.parametrize("run", ["free_run", "constrained_run"])
def test_recorded_tau_des_is_the_controller_at_the_recorded_sample(request, robot_model, run):
    """tau_des[k] is bitwise the controller's output at the recorded sample itself: impedance_torque at
    (q[k], dq[k], t_k = k dt), with the end point, its LOCAL_WORLD_ALIGNED Jacobian and g(q) from
    end_point_terms(q[k]) and the task from the start's end point to the goal. Guards the loop's order:
    a controller run one step ahead (at t_{k+1}, or at q_{k+1} / dq_{k+1}) records a different tau_des[k].
    Bitwise: the loop calls the same functions on the same values, and every operation on its batch axis is
    elementwise (module docstring of simulation.py), so a batch of one has the bits of the unbatched call."""
    trace, ctrl, dt = request.getfixturevalue(run), Config().controller, Config().simulation.dt
    data = robot_model.create_data()
    task = ImpedanceTask(end_effector_position(robot_model, data, np.array(Q0)), np.array(GOAL))
    for k in CONTROLLER_SAMPLES:
        position, jacobian, gravity = (a.copy() for a in end_point_terms(robot_model, data, trace.q[k]))
        _, tau_star = impedance_torque(position, jacobian, trace.dq[k], gravity, task, k * dt, ctrl,
                                       robot_model.torque_limit)
        np.testing.assert_array_equal(trace.tau_des[k], tau_star, err_msg=f"sample {k}")


def test_identical_reruns_are_bitwise_identical(robot_model, obstacle, constrained_run):
    """Rerunning the constrained scenario gives bitwise identical arrays (NaN in the same places), and a
    shorter run is a bitwise prefix of the longer one."""
    rerun = simulate(Config(), Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)
    for name, values in constrained_run.arrays.items():
        np.testing.assert_array_equal(rerun[name], values, err_msg=name)
    assert rerun.goal_reached == constrained_run.goal_reached

    short = simulate(
        Config(simulation=SimulationConfig(duration=1.0)), Scenario(Q0, GOAL, obstacle[None]),
        with_constraints=True, robot=robot_model,
    )
    assert short.samples == 501
    for name, values in constrained_run.arrays.items():
        np.testing.assert_array_equal(short[name], values[:501], err_msg=name)


def test_blas_runs_on_one_thread_while_simulating(monkeypatch, robot_model, obstacle):
    """Every BLAS and OpenMP pool is at one thread inside the loop, whatever the process had, so that a
    run in this process gives the bits a pinned worker process gives (with more threads OpenBLAS sums the
    products of large row stacks in another order); the process's own setting is restored afterwards."""
    from threadpoolctl import threadpool_info, threadpool_limits

    import safeqp_cli.simulation as simulation

    seen = []
    step = simulation.forward_dynamics

    def recording(*args):
        seen.append(max((pool["num_threads"] for pool in threadpool_info()), default=1))
        return step(*args)

    monkeypatch.setattr(simulation, "forward_dynamics", recording)
    config = Config(simulation=SimulationConfig(duration=0.01))
    with threadpool_limits(limits=2):
        before = [pool["num_threads"] for pool in threadpool_info()]
        simulate(config, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)
        assert [pool["num_threads"] for pool in threadpool_info()] == before
    assert len(seen) == config.simulation.samples and set(seen) == {1}


def test_constrained_run_solves_its_rows(constrained_run, robot_model, obstacle):
    """With the obstacle on the free trajectory the constrained run has safety rows at some samples; every
    QP with rows is recorded as solved; the recorded torque satisfies the rows rebuilt from the recorded
    state; samples without rows use the closed form tau*/(1 + eps) bitwise."""
    trace = constrained_run
    assert trace.status == "completed"
    _assert_trace_layout(trace, 2501, 1)
    with_rows = trace.qp_rows > 0
    assert with_rows.any()
    assert np.all(trace.qp_status[with_rows] == QPStatus.SOLVED)
    assert np.all(trace.qp_status == QPStatus.SOLVED)
    np.testing.assert_array_equal(trace.tau_qp[~with_rows], trace.tau_des[~with_rows] / (1 + EPS))
    cfg = Config()
    data = robot_model.create_data()
    for k in np.nonzero(with_rows)[0][::20]:
        state = compute_state(robot_model, data, trace.q[k], trace.dq[k])
        contacts = find_contacts(state, obstacle[None], R_PHI)
        tau_e, _ = human_reaction(state, contacts, cfg.human)
        impact, _ = impact_energy_rows(state, obstacle[None], tau_e, 0.002, cfg.limits)
        force, _ = contact_force_rows(state, contacts, tau_e, cfg.limits.force_safe)
        assert impact.count + force.count == trace.qp_rows[k]
        rows = impact.stack(force)
        slack = (rows.A @ trace.tau_qp[k] - rows.b) / np.linalg.norm(rows.A, axis=1)
        assert np.all(slack <= ROW_TOL), f"sample {k}"


def test_unconstrained_run_touches_the_obstacle(unconstrained_run, robot_model, obstacle):
    """Without constraints the robot meets the obstacle: contact_force is recorded (non-NaN) at some
    samples, the human's torque tau_e is non-zero there, no row enters the QP, and the recorded force is
    u_cphi^T pinv(J_c^T) tau_{k-1} of the previous step's torque (as the paper's code)."""
    trace = unconstrained_run
    contact = np.isfinite(trace.contact_force)
    assert contact.any()
    assert np.all(trace.qp_rows == 0)
    samples = np.nonzero(contact.any(axis=(1, 2)))[0]
    assert OBSTACLE_SAMPLE in samples
    assert np.all(np.abs(trace.tau_contact[samples]).max(axis=1) > 0)
    assert np.all(trace.tau_contact[~contact.any(axis=(1, 2))] == 0)
    data = robot_model.create_data()
    for k in samples:
        state = compute_state(robot_model, data, trace.q[k], trace.dq[k])
        contacts = find_contacts(state, obstacle[None], R_PHI)
        tau_e, _ = human_reaction(state, contacts, Config().human)
        np.testing.assert_allclose(trace.tau_contact[k], tau_e, rtol=0, atol=1e-9)
        _, diag = contact_force_rows(state, contacts, tau_e, 150.0)
        previous = trace.tau[k - 1] if k > 0 else np.zeros(6)
        np.testing.assert_allclose(trace.contact_force[k], diag.force(previous), rtol=1e-12, atol=1e-9)


def test_force_rows_enter_at_contact(robot_model, obstacle):
    """With only the force constraint enabled the robot still meets the obstacle (no impact row slows it):
    each sample has one force row per link in contact and no other, every QP is solved, and the applied
    torque satisfies u_cphi^T pinv(J_c^T) tau <= F_safe rebuilt from the recorded state."""
    cfg = Config(constraints=ConstraintsConfig(safety=(ContactForceConfig(),)),
                 simulation=SimulationConfig(duration=2.2))
    trace = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)
    in_contact = np.isfinite(trace.contact_distance).sum(axis=(1, 2))
    assert in_contact.sum() > 0
    np.testing.assert_array_equal(trace.qp_rows, in_contact)
    assert np.all(trace.qp_status == QPStatus.SOLVED)
    data = robot_model.create_data()
    binding = 0
    for k in np.nonzero(in_contact)[0]:
        state = compute_state(robot_model, data, trace.q[k], trace.dq[k])
        contacts = find_contacts(state, obstacle[None], R_PHI)
        tau_e, _ = human_reaction(state, contacts, cfg.human)
        np.testing.assert_allclose(trace.tau_contact[k], tau_e, rtol=0, atol=1e-9)
        rows, _ = contact_force_rows(state, contacts, tau_e, cfg.limits.force_safe)
        slack = (rows.A @ trace.tau_qp[k] - rows.b) / np.linalg.norm(rows.A, axis=1)
        assert np.all(slack <= ROW_TOL), f"sample {k}"
        binding += int(np.any(slack > -1e-6))
    assert binding > 0  # the force row really shaped the torque at some contact samples


def test_torque_limit_clips_the_qp_solution(obstacle):
    """With a 100 N m actuator limit the impact rows ask for more than the limit at some samples: the applied
    torque is the QP solution clipped to +-100 N m (eq. 53, not a QP bound) and tau* is clipped too (eq. 43)."""
    limit = 100.0
    cfg = Config(robot=RobotConfig(torque_limit=limit), simulation=SimulationConfig(duration=2.0))
    trace = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=load_robot(cfg.robot))
    assert np.any(np.abs(trace.tau_qp) > limit)
    np.testing.assert_array_equal(trace.tau, np.clip(trace.tau_qp, -limit, limit))
    assert np.all(np.abs(trace.tau_des) <= limit)


def test_per_joint_torque_limits_are_never_exceeded(obstacle):
    """robot.torque_limit per joint: every joint's applied torque and tau* stay within its own limit, which
    some joints reach (tau* = its clip, eq. 43; tau = the clipped QP solution)."""
    limits = (150.0, 120.0, 90.0, 60.0, 30.0, 15.0)  # [N m]
    cfg = Config(robot=RobotConfig(torque_limit=limits), simulation=SimulationConfig(duration=2.0))
    robot_model = load_robot(cfg.robot)
    np.testing.assert_array_equal(robot_model.torque_limit, limits)
    for constrained in (False, True):
        trace = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=constrained, robot=robot_model)
        assert np.all(np.abs(trace.tau) <= np.array(limits)) and np.all(np.abs(trace.tau_des) <= np.array(limits))
        np.testing.assert_array_equal(trace.tau, np.clip(trace.tau_qp, -np.array(limits), np.array(limits)))
        at_limit = np.isclose(np.abs(np.vstack([trace.tau, trace.tau_des])), limits, rtol=0, atol=1e-12).any(axis=0)
        assert at_limit.sum() >= 2  # joints of different limits each saturate at their own


def test_qp_slack_is_what_the_clipping_undid(obstacle):
    """torque_limit: clip (the paper): qp_slack is the largest violation of the safety rows by the applied
    (clipped) torque, rebuilt here from the recorded state; it is > 0 at samples where the QP solution was
    clipped against a binding row and 0 at every sample whose torque the limit left alone."""
    limit = 100.0
    cfg = Config(robot=RobotConfig(torque_limit=limit), simulation=SimulationConfig(duration=2.0))
    robot = load_robot(cfg.robot)
    trace = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot)
    clipped = np.any(trace.tau != trace.tau_qp, axis=1)
    assert np.all(trace.qp_slack[~clipped] == 0) and np.any(trace.qp_slack[clipped] > 0)
    data = robot.create_data()
    from safeqp_cli.safety import build_constraints
    from safeqp_cli.simulation import safety_step

    for k in np.flatnonzero(trace.qp_slack > 0)[:20]:
        state = compute_state(robot, data, trace.q[k], trace.dq[k])
        rows = safety_step(state, obstacle[None], cfg, build_constraints(cfg)).torque_rows
        assert trace.qp_slack[k] == pytest.approx(rows.largest_violation(trace.tau[k]), rel=1e-9)


def test_torque_limit_inside_the_qp(obstacle):
    """torque_limit: qp: the QP's torque is within +-tau_max, so the limit never changes it (tau = tau_qp),
    and where the safety rows could hold with it they do (qp_slack 0); the paper's clip arm, on the same
    scenario, has samples whose rows the clipping undid."""
    limit = 100.0
    base = Config(robot=RobotConfig(torque_limit=limit), simulation=SimulationConfig(duration=2.0))
    robot = load_robot(base.robot)
    boxed = with_overrides(base, "constraints", torque_limit="qp")
    trace = simulate(boxed, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot)
    assert np.all(np.abs(trace.tau_qp) <= limit + 1e-6)
    np.testing.assert_allclose(trace.tau, trace.tau_qp, rtol=0, atol=1e-6)
    assert np.all(trace.qp_status == QPStatus.SOLVED)
    clipped = simulate(base, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot)
    assert (clipped.qp_slack > 0).sum() > (trace.qp_slack > 0).sum()


def test_declared_fields_are_recorded(robot_model, obstacle):
    """A constraint's declared fields are in both arms' traces with their shapes; the arm with constraints
    records them at every sample with an obstacle (impact_rows + force_rows = qp_rows), the other leaves
    them at their blank value."""
    cfg = with_overrides(Config(simulation=SimulationConfig(duration=2.2)), "constraints", safety=(
        ImpactEnergyConfig(per_link=True), ContactForceConfig(activation_distance=0.05)))
    on = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)
    off = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=False, robot=robot_model)
    for trace in (on, off):
        assert {"impact_rows", "impact_guarded", "force_rows"} <= set(trace.arrays)
        assert trace["impact_rows"].shape == (on.samples,)
    np.testing.assert_array_equal(on["impact_rows"] + on["force_rows"], on.qp_rows)
    assert on["force_rows"].max() >= 1 and on["impact_rows"].max() >= 2
    assert not off["impact_rows"].any() and not off["force_rows"].any()


def test_nan_conventions(constrained_run, unconstrained_run):
    """approach_* are NaN together exactly where there is no approaching point, finite elsewhere;
    contact_force and contact_distance are NaN together exactly where there is no contact, the distance is
    below r_phi where finite, and contact_degenerate is 0 without contact."""
    approach = ("approach_energy", "approach_energy_limit", "approach_distance", "approach_velocity",
                "approach_mass", "approach_jacobian_norm", "approach_link", "approach_s")
    for trace in (constrained_run, unconstrained_run):
        missing = np.isnan(trace.approach_link)
        assert missing.any() and (~missing).any()
        for name in approach:
            np.testing.assert_array_equal(np.isnan(trace[name]), missing, err_msg=name)
        present = ~missing
        assert np.all(trace.approach_energy_limit[present] >= 3.0)
        # >= 0 on the approaching part; at its cut (often the closest point) the rate is 0 up to rounding.
        assert np.all(trace.approach_velocity[present] >= -ROUND_VEL)
        assert np.all(np.isin(trace.approach_link[present], np.arange(1, 7)))
        assert np.all((trace.approach_s[present] >= 0) & (trace.approach_s[present] <= 1))

        no_contact = np.isnan(trace.contact_distance)
        np.testing.assert_array_equal(np.isnan(trace.contact_force), no_contact)
        assert np.all(trace.contact_distance[~no_contact] < R_PHI)
        assert np.all(trace.contact_degenerate[no_contact] == 0)


def test_acceleration_formulation_matches_torque_formulation(robot_model, obstacle):
    """Over the first second of the obstacle scenario (rows present from the second sample) the QP in the
    joint acceleration (eq. 23, 26) applies the same torques as the QP in the torque (eq. 24, 25)."""
    short = SimulationConfig(duration=1.0)
    scenario = Scenario(Q0, GOAL, obstacle[None])
    torque = simulate(Config(simulation=short), scenario, with_constraints=True, robot=robot_model)
    acc = simulate(
        Config(simulation=short, constraints=ConstraintsConfig(formulation="acceleration")), scenario,
        with_constraints=True, robot=robot_model,
    )
    assert (acc.qp_rows > 0).sum() > 100
    np.testing.assert_array_equal(acc.qp_rows, torque.qp_rows)
    assert np.all(acc.qp_status == QPStatus.SOLVED)
    np.testing.assert_allclose(acc.tau, torque.tau, rtol=0, atol=FORMULATION_TOL)


def test_constraints_without_obstacles_change_nothing(robot_model, free_run):
    """with_constraints=True on a scenario without obstacles has no rows and is bitwise the free run."""
    trace = simulate(Config(), Scenario(Q0, GOAL), with_constraints=True, robot=robot_model)
    for name, values in free_run.arrays.items():
        np.testing.assert_array_equal(trace[name], values, err_msg=name)


def test_divergence_is_reported(robot_model):
    """A joint faster than simulation.max_joint_velocity ends the run as 'diverged' with a message naming
    the limit; the remaining samples stay NaN and the goal is not reached."""
    cfg = Config(simulation=SimulationConfig(duration=0.2, max_joint_velocity=0.05))
    trace = simulate(cfg, Scenario(Q0, GOAL), with_constraints=False, robot=robot_model)
    assert trace.status == "diverged"
    assert "max_joint_velocity" in trace.message
    assert trace.goal_reached is False
    last = int(np.nonzero(np.isfinite(trace.t))[0].max())
    assert 0 < last < trace.samples - 1
    assert np.all(np.isnan(trace.q[last + 1 :])) and np.all(np.isnan(trace.tau[last + 1 :]))
    assert np.abs(trace.dq[last] + 0.002 * trace.ddq[last]).max() > 0.05


def test_wrong_joint_count_is_rejected(robot_model):
    """A q0 with the wrong number of joints is an error, not a silent broadcast."""
    with pytest.raises(ValueError, match="6 joints"):
        simulate(Config(simulation=SimulationConfig(duration=0.01)), Scenario(Q0[:5], GOAL), False, robot=robot_model)


def test_inactive_rows_do_not_change_the_motion(free_run, constrained_run):
    """Until a safety row first binds (tau_qp departs from tau*/(1 + eps)), the constrained run follows
    the free run: rows that do not bind must not change the motion."""
    binding = np.abs(constrained_run.tau_qp - constrained_run.tau_des / (1 + EPS)).max(axis=1) > INACTIVE_TOL
    first = int(np.argmax(binding))
    assert binding.any() and first > 0
    np.testing.assert_allclose(constrained_run.tau[:first], free_run.tau[:first], rtol=0, atol=INACTIVE_TOL)


def test_last_sample_is_not_judged_for_divergence(robot_model):
    """The state after the last sample is neither recorded nor judged: a run whose every recorded sample
    is within the speed cap completes, even if the unrecorded next step would exceed it."""
    probe = simulate(Config(simulation=SimulationConfig(duration=0.1)), Scenario(Q0, GOAL), False, robot=robot_model)
    speeds = np.abs(probe.dq).max(axis=1)
    nxt = np.abs(probe.dq[-1] + 0.002 * probe.ddq[-1]).max()
    assert nxt > speeds.max(), "the scenario must accelerate at its end for this test"
    cap = 0.5 * (speeds.max() + nxt)
    trace = simulate(Config(simulation=SimulationConfig(duration=0.1, max_joint_velocity=cap)), Scenario(Q0, GOAL),
                     False, robot=robot_model)
    assert trace.status == "completed" and np.isfinite(trace.t).all()


# ----------------------------------------------------------------------------- lockstep batches


def _assert_same_trace(a, b, label: str) -> None:
    assert (a.status, a.message, a.goal_reached) == (b.status, b.message, b.goal_reached), label
    for name in a.arrays:
        assert np.array_equal(a[name], b[name], equal_nan=True), f"{label}: {name}"


@pytest.mark.parametrize("spring", ["point", "paper_code"])
@pytest.mark.parametrize("formulation", ["torque", "acceleration"])
@pytest.mark.parametrize("with_constraints", [False, True], ids=["without", "with"])
def test_lockstep_batch_is_bitwise_each_scenario_alone(robot_model, obstacle, with_constraints, formulation, spring):
    """simulate_many gives every scenario the bits simulate gives it alone, in a batch mixing free motion,
    an obstacle and scenarios that diverge and leave the batch half-way, ahead of the obstacle scenario
    (whose per-scenario state must then move up a row), in both formulations and with both springs."""
    base = with_overrides(with_overrides(Config(), "constraints", formulation=formulation),
                          "controller", spring_wrench=spring)
    _assert_lockstep_is_alone(base, robot_model, obstacle, with_constraints)


@pytest.mark.parametrize("formulation", ["torque", "acceleration"])
def test_lockstep_batch_with_tasks_is_bitwise_each_scenario_alone(robot_model, obstacle, formulation):
    """The same with a posture and an orientation task: their objectives are computed per scenario, from its
    own start, so a batch still gives every scenario its bits alone."""
    base = with_overrides(with_overrides(Config(), "constraints", formulation=formulation), "controller", tasks=TASKS)
    _assert_lockstep_is_alone(base, robot_model, obstacle, True)


def _assert_lockstep_is_alone(base, robot_model, obstacle, with_constraints) -> None:
    near = np.array(Q0) + 0.3
    free = [Scenario(Q0, GOAL), Scenario(near, GOAL), Scenario(-near, GOAL)]
    probe = with_overrides(base, "simulation", duration=0.6)
    fastest = [np.abs(simulate(probe, s, with_constraints, robot=robot_model).dq).max() for s in free]
    # A speed cap below the fastest free scenario: it diverges; the obstacle scenario comes last.
    batch = [free[i] for i in np.argsort(fastest)[::-1]] + [Scenario(Q0, GOAL, obstacle[None])]
    cap = 0.5 * (sorted(fastest)[-1] + sorted(fastest)[-2])
    cfg = with_overrides(probe, "simulation", max_joint_velocity=cap)
    traces = simulate_many(cfg, batch, with_constraints, robot=robot_model)
    alone = [simulate(cfg, s, with_constraints, robot=robot_model) for s in batch]
    statuses = [t.status for t in alone]
    assert statuses[0] == "diverged" and "completed" in statuses, "the batch must lose its first member on the way"
    for i, (got, want) in enumerate(zip(traces, alone)):
        _assert_same_trace(got, want, f"scenario {i}")


def test_empty_batch(robot_model):
    assert simulate_many(Config(), [], False, robot=robot_model) == []


def test_obstacle_run_follows_the_free_motion_until_contact(robot_model, free_run, unconstrained_run):
    """Before the first contact the human exerts no force and the unconstrained robot is bitwise on its
    free trajectory, so it meets the obstacle placed on that trajectory (docs/method.md, Scenario search: the
    obstacle)."""
    in_contact = np.any(unconstrained_run.contact_distance[:, 0, :] < R_PHI, axis=1)
    first = int(np.argmax(in_contact))
    assert in_contact.any() and 0 < first <= OBSTACLE_SAMPLE
    for name in ("q", "dq", "tau", "ee", "goal_error", "goal_velocity"):
        np.testing.assert_array_equal(unconstrained_run[name][: first + 1], free_run[name][: first + 1], err_msg=name)
    # The contact force acts from the first contact sample on.
    np.testing.assert_array_equal(unconstrained_run.ddq[:first], free_run.ddq[:first])
    assert np.all(unconstrained_run.tau_contact[:first] == 0) and np.any(unconstrained_run.tau_contact[first] != 0)


def test_a_second_pass_predicts_under_the_first_pass_torque(robot_model, obstacle, safety_context):
    """prediction_passes: predict_again rebuilds a step's rows at the pose predicted under another torque,
    bitwise those of a step predicted under that torque from the start; a run with one pass and one with
    two are the same until a predicted row first changes the torque, and differ after."""
    from functools import partial

    from safeqp_cli.safety import build_constraints, predict_pose
    from safeqp_cli.simulation import predict_again, safety_step

    cfg = with_overrides(Config(simulation=SimulationConfig(duration=2.2)), "constraints", torque_limit="qp",
                         safety=(ImpactEnergyConfig(per_link=True, predict=True), ContactForceConfig(pose="both")))
    constraints, data = build_constraints(cfg), robot_model.create_data()
    one = simulate(with_overrides(cfg, "constraints", prediction_passes=1), Scenario(Q0, GOAL, obstacle[None]),
                   with_constraints=True, robot=robot_model)
    two = simulate(cfg, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)
    changed = np.flatnonzero(np.abs(one.tau_qp - one.tau_des / (1 + EPS)).max(axis=1) > INACTIVE_TOL)
    assert len(changed) > 0
    first = changed[0]
    np.testing.assert_array_equal(one.q[: first + 1], two.q[: first + 1])
    assert not np.array_equal(one.tau_qp[first], two.tau_qp[first])
    state = compute_state(robot_model, data, one.q[first], one.dq[first])
    ref, other = one.tau_des[first] / (1 + EPS), one.tau_qp[first]
    step = safety_step(state, obstacle[None], cfg, constraints, partial(predict_pose, robot_model, data, tau=ref))
    again = predict_again(step, constraints, cfg, partial(predict_pose, robot_model, data, tau=other))
    direct = safety_step(state, obstacle[None], cfg, constraints, partial(predict_pose, robot_model, data, tau=other))
    assert again.rows.A.tobytes() == direct.rows.A.tobytes() and again.rows.b.tobytes() == direct.rows.b.tobytes()


# ----------------------------------------------------------------------------- added tasks in the loop


@pytest.fixture(scope="module")
def tasked():
    """Config with TASKS, the reference scenario's free motion under it and an obstacle on it (link 4, s = 0.5,
    sample 500), each run 1.6 s."""
    config = with_overrides(with_overrides(Config(), "controller", tasks=TASKS), "simulation", duration=1.6)
    robot_model = load_robot(config.robot)
    free = simulate(config, Scenario(Q0, GOAL), False, robot=robot_model)
    points = wire_points(robot_model, robot_model.create_data(), free.q[500])
    return config, robot_model, free, points[3] + 0.5 * (points[4] - points[3])


def _task_minimizer(config, robot_model, data, trace, k, start):
    """The tasks' unconstrained optimum at recorded sample k, rebuilt from the recorded state and tau_des."""
    from safeqp_cli.qp import objective_qp, task_objective
    from safeqp_cli.tasks import TaskContext, build_tasks, end_point_rotation

    state = compute_state(robot_model, data, trace.q[k], trace.dq[k])
    context = TaskContext(state, end_point_rotation(robot_model, data, trace.q[k]), trace.tau_des[k],
                          config.controller.regularization, start)
    return objective_qp(task_objective(build_tasks(config, robot_model), context),
                        ConstraintRows.empty(6, "torque")).unconstrained_minimizer()


def test_inertia_metric_with_tasks_weighs_the_end_point_term_where_rows_bind(tasked):
    """With added tasks the weighed QP keeps the tasks' minimiser: the run is the torque norm's bit for bit
    until the torque norm's QP first leaves the free run's torque (a row binds); there its torque is the
    optimum of the tasks' objective with the end-point term's identity replaced by W (h = 2 (1 + eps)),
    rebuilt from the recorded sample, and not that of another weight."""
    from safeqp_cli.qp import SolverConfig, inertia_metric, objective_qp, solve, task_objective
    from safeqp_cli.tasks import TaskContext, build_tasks, end_point_rotation, end_point_weight, task_start

    config, robot_model, free, obstacle = tasked
    scenario = Scenario(Q0, GOAL, obstacle[None])
    plain = simulate(config, scenario, with_constraints=True, robot=robot_model)
    weighed = simulate(with_overrides(config, "constraints", correction_metric="inertia"), scenario,
                       with_constraints=True, robot=robot_model)
    first = _first_binding_step(weighed, plain, free.tau_qp)
    data = robot_model.create_data()
    state = compute_state(robot_model, data, weighed.q[first], weighed.dq[first])
    context = TaskContext(state, end_point_rotation(robot_model, data, weighed.q[first]), weighed.tau_des[first],
                          EPS, task_start(robot_model, data, np.array(Q0)))
    objective = task_objective(build_tasks(config, robot_model), context)
    assert np.all(weighed.tau_contact[first] == 0)  # before contact: the energy rows are the step's only rows
    rows, _ = impact_energy_rows(state, obstacle[None], weighed.tau_contact[first], config.simulation.dt,
                                 config.limits)
    metric = inertia_metric(state.mass_matrix_inv)

    def optimum(weight):
        tau, status = solve(objective_qp(objective, rows, metric=metric, metric_weight=weight),
                            SolverConfig(name="daqp"))
        assert status is QPStatus.SOLVED
        return tau

    np.testing.assert_allclose(weighed.tau_qp[first], optimum(end_point_weight(EPS)), rtol=0, atol=METRIC_TOL)
    assert np.abs(weighed.tau_qp[first] - optimum(EPS)).max() > 1e3 * METRIC_TOL


def test_tasks_set_the_torque_without_rows(tasked):
    """With added tasks, a free motion applies the tasks' unconstrained optimum (a linear solve, no solver), bit for
    bit as rebuilt from the recorded sample, and every sample records a solved QP without rows."""
    from safeqp_cli.tasks import task_start

    config, robot_model, free, _ = tasked
    data = robot_model.create_data()
    start = task_start(robot_model, data, np.array(Q0))
    assert np.all(free.qp_rows == 0) and np.all(free.qp_status == QPStatus.SOLVED)
    assert np.abs(free.tau_qp - free.tau_des / (1 + EPS)).max() > 1.0  # the tasks change the torque
    for k in (0, 1, 2, 417, 799, 800):  # the start, the first steps, the middle and the end of the 1.6 s
        assert free.tau_qp[k].tobytes() == _task_minimizer(config, robot_model, data, free, k, start).tobytes(), k


@pytest.mark.parametrize("torque_limit", ["clip", "qp"])
@pytest.mark.parametrize("solver", ["clarabel", "daqp"])
def test_tasks_with_safety_rows(tasked, solver, torque_limit):
    """An obstacle on the tasks' own free motion with both constraints: every QP (the tasks' Hessian, not a multiple
    of I) is solved by either solver, the applied torque meets every row but where the torque limit undid it
    (qp_slack), rows bind at some samples, the torque limits hold inside the QP with torque_limit: qp, and
    samples without rows apply the tasks' unconstrained optimum."""
    from safeqp_cli.tasks import task_start

    config, robot_model, _, obstacle_point = tasked
    config = with_overrides(with_overrides(config, "solver", name=solver), "constraints", torque_limit=torque_limit)
    trace = simulate(config, Scenario(Q0, GOAL, obstacle_point[None]), True, robot=robot_model)
    assert trace.status == "completed" and np.all(trace.qp_status == QPStatus.SOLVED)
    data = robot_model.create_data()
    start = task_start(robot_model, data, np.array(Q0))
    binding = 0
    for k in range(0, trace.samples, 10):
        optimum = _task_minimizer(config, robot_model, data, trace, k, start)
        if trace.qp_rows[k] == 0:
            np.testing.assert_allclose(trace.tau_qp[k], optimum, rtol=0, atol=0 if torque_limit == "clip" else ROW_TOL)
        binding += int(np.abs(trace.tau_qp[k] - optimum).max() > INACTIVE_TOL)
    assert binding > 0, "the rows must shape the torque at some samples"
    assert (trace.qp_rows > 0).sum() > 100
    # Within the limits the applied torque is the QP's, which meets every row (qp_slack: its largest violation).
    within = np.abs(trace.tau_qp).max(axis=1) <= 320.0
    assert np.all(trace.qp_slack[within] == 0)
    if torque_limit == "qp":
        assert np.abs(trace.tau_qp).max() <= 320.0 + ROW_TOL


def test_tasks_in_the_acceleration_form(tasked):
    """The acceleration QP with added tasks (objective H mapped to M H M, M (H o + c)) applies the torques of the
    torque QP over the obstacle run."""
    config, robot_model, _, obstacle_point = tasked
    scenario = Scenario(Q0, GOAL, obstacle_point[None])
    torque = simulate(config, scenario, True, robot=robot_model)
    acc = simulate(with_overrides(config, "constraints", formulation="acceleration"), scenario, True, robot=robot_model)
    assert (acc.qp_rows > 0).sum() > 100 and np.all(acc.qp_status == QPStatus.SOLVED)
    np.testing.assert_allclose(acc.tau, torque.tau, rtol=0, atol=FORMULATION_TOL)


def test_tasks_keep_the_obstacle_run_on_the_free_motion_until_contact(tasked):
    """With added tasks too, the unconstrained obstacle run is bitwise the free motion until its first contact:
    the scenario search places obstacles on free motions of the same config."""
    config, robot_model, free, obstacle_point = tasked
    run = simulate(config, Scenario(Q0, GOAL, obstacle_point[None]), False, robot=robot_model)
    first = int(np.argmax(np.any(run.contact_distance[:, 0, :] < R_PHI, axis=1)))
    assert 0 < first <= 500
    for name in ("q", "dq", "tau", "tau_qp", "ee"):
        np.testing.assert_array_equal(run[name][: first + 1], free[name][: first + 1], err_msg=name)


# ----------------------------------------------------------------------------- capsule links
#: The constraint variants whose radius-0 traces are compared: the paper's, the combination that holds the limits
#: (per-link predicted rows, the guard, pre-contact and predicted force rows, torque limits in the QP), the speed
#: barrier, the kinetic-energy guard and the acceleration form.
VARIANT_CONFIGS = (None, "configs/safest.yaml", "configs/ablation/speed_barrier.yaml", "configs/ablation/guard.yaml",
                   "configs/ablation/acceleration.yaml")
CAPSULE_RADIUS = 0.05  # [m], every link
DISTANCE_TOL = 1e-12  # |o - p| - r against the wire's |o - p| minus r: rounding of distances of ~1 m [m]


@pytest.mark.parametrize("variant", VARIANT_CONFIGS, ids=lambda v: "paper" if v is None else v.split("/")[-1][:-5])
def test_zero_radii_through_the_capsule_arithmetic_are_the_wires_traces(robot_model, wire_scenarios, variant):
    """A robot whose every radius is 0 but which takes the capsule code path (surface points, surface
    Jacobians, angular Jacobians) records bitwise the wire's traces, in both arms of every variant: radius 0
    gives exactly today's rows and traces."""
    import dataclasses
    from pathlib import Path

    from safeqp_cli import load_config

    base = Config() if variant is None else load_config(Path(__file__).resolve().parent.parent / variant)
    config = with_overrides(base, "simulation", duration=0.3)
    scenarios = [Scenario(s["q0"], s["goal"], np.array(s["obstacles"]).reshape(-1, 3)) for s in wire_scenarios]
    forced = dataclasses.replace(robot_model, capsules=True)
    for arm in (False, True):
        wire = simulate_many(config, scenarios, arm, robot_model)
        capsule = simulate_many(config, scenarios, arm, forced)
        for a, b in zip(wire, capsule):
            assert a.arrays.keys() == b.arrays.keys()
            for name in a.arrays:
                assert a.arrays[name].tobytes() == b.arrays[name].tobytes(), name


def test_capsules_meet_the_obstacle_sooner_by_their_radius(obstacle, unconstrained_run):
    """Without constraints and before any contact the motion does not depend on the links' geometry: capsules of
    radius r record the wire's approaching point (link, s, speed, energy) at the distance d - r, and touch the
    obstacle first at an earlier sample."""
    capsules = with_overrides(Config(), "robot", radii=CAPSULE_RADIUS)
    wire, capsule = unconstrained_run, simulate(capsules, Scenario(Q0, GOAL, obstacle[None]), False)

    def first_contact(trace):
        return int(np.flatnonzero(np.isfinite(trace.contact_distance).any(axis=(1, 2)))[0])

    touch = first_contact(capsule)
    assert 0 < touch < first_contact(wire)
    before = slice(0, touch)
    for name in ("approach_link", "approach_s"):
        assert capsule[name][before].tobytes() == wire[name][before].tobytes(), name
    np.testing.assert_allclose(capsule.approach_distance[before], wire.approach_distance[before] - CAPSULE_RADIUS,
                               rtol=0, atol=DISTANCE_TOL)
    np.testing.assert_allclose(capsule.approach_energy[before], wire.approach_energy[before], rtol=1e-9, atol=1e-12)
    assert np.nanmax(capsule.contact_distance[touch]) < R_PHI


def _first_binding_step(weighed, plain, unbound_tau_qp) -> int:
    """The first step k at which ``plain``'s QP torque leaves ``unbound_tau_qp`` (its torque without binding
    rows): a row binds. ``weighed`` must be ``plain`` bit for bit before it and differ there."""
    binding = np.any(plain.tau_qp != unbound_tau_qp, axis=1)
    first = int(np.argmax(binding))
    assert binding.any() and first > 0
    np.testing.assert_array_equal(weighed.tau[:first], plain.tau[:first])
    np.testing.assert_array_equal(weighed.q[: first + 1], plain.q[: first + 1])
    assert np.abs(weighed.tau_qp[first] - plain.tau_qp[first]).max() > INACTIVE_TOL
    return first


def test_inertia_metric_changes_only_the_steps_whose_rows_bind(robot_model, obstacle, constrained_run):
    """constraints.correction_metric: inertia keeps the paper's torque bit for bit until a row first binds
    (the weighed objective has the same minimiser, returned in closed form), then meets the binding rows
    with another torque, whose rows hold as the torque norm's do."""
    weighed = with_overrides(Config(), "constraints", correction_metric="inertia")
    trace = simulate(weighed, Scenario(Q0, GOAL, obstacle[None]), with_constraints=True, robot=robot_model)
    first = _first_binding_step(trace, constrained_run, constrained_run.tau_des / (1 + EPS))
    data = robot_model.create_data()
    state = compute_state(robot_model, data, trace.q[first], trace.dq[first])
    rows, _ = impact_energy_rows(state, obstacle[None], trace.tau_contact[first], Config().simulation.dt,
                                 Config().limits)
    assert rows.count and np.all(rows.A @ trace.tau_qp[first] - rows.b <= ROW_TOL * np.linalg.norm(rows.A, axis=1))
