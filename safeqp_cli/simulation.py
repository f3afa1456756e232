"""The time-stepping loop: controller -> safety rows -> QP -> torque limit -> dynamics.

Each step k (paper Sec. VI-A, eq. 19-21):

    ddq_k    = M^-1 (tau_k + tau_e,k - gamma_k)
    dq_k+1   = dq_k + dt ddq_k
    q_k+1    = q_k + dt dq_k + dt^2/2 ddq_k

with tau_k the QP solution clipped to +-tau_max (eq. 53; deliberately not a QP bound).

``simulate_many`` steps several scenarios in lockstep: Pinocchio, the safety rows and
the QPs run per scenario, the controller and the integration once for all of them on
arrays with a leading scenario axis. Every operation on those arrays is elementwise,
so each scenario gets exactly the bits it gets alone (``simulate`` is a batch of one).
Without constraints, a scenario with an obstacle follows its free motion bit for bit
until it first touches the obstacle: the scenario search places obstacles on free motions.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np
from threadpoolctl import threadpool_limits

from .config import Config
from .controller import ImpedanceTask, fallback_torque, impedance_torque, matrix_times
from .qp import QPSolver, inertia_metric, objective_qp, safety_inequalities, task_objective
from .obstacles import Obstacles, obstacle_set
from .robot import (
    RobotModel,
    RobotState,
    compute_state,
    end_effector_position,
    end_point_terms,
    forward_dynamics,
    load_robot,
)
from .safety import ConstraintRows, ContactDiagnostics, ImpactDiagnostics
from .safety.context import PredictedPose, SafetyContext, predict_pose
from .safety.rows import read_only
from .safety.measure import measure_step
from .safety.registry import SafetyConstraint, build_constraints, constraint_fields
from .scenario import Scenario
from .tasks import (
    Objective, TaskContext, build_tasks, end_point_objective, end_point_rotation, end_point_weight, task_start,
)
from .trace import QPStatus, Trace, allocate_traces, reached_goal

#: A QP torque this close [N m] to the one the pose was predicted under moves the predicted pose by
#: dt^2/2 M^-1 x 1e-6, about 1e-10 rad: no new prediction pass.
PREDICTION_TOL = 1e-6

#: Violations of a safety row [N m] below this are solver round-off and recorded as qp_slack = 0
#: (an interior-point solution meets its rows to about the solver tolerance, 1e-8 relative).
SLACK_ROUNDOFF = 1e-6


@dataclass
class SafetyStep:
    """Contact torque, safety rows and diagnostics of one step with obstacles.

    ``rows`` are in the QP's decision variable, ``torque_rows`` the same rows on the torque;
    ``context`` is what the constraints read.
    """

    tau_external: np.ndarray
    rows: ConstraintRows
    torque_rows: ConstraintRows
    impact: ImpactDiagnostics
    contact: ContactDiagnostics
    in_contact: bool
    diagnostics: dict[str, object]
    context: SafetyContext


def safety_step(
    state: RobotState,
    obstacles: Obstacles | np.ndarray,
    config: Config,
    constraints: tuple[SafetyConstraint, ...] = (),
    predictor: Callable[[SafetyContext], PredictedPose] | None = None,
) -> SafetyStep:
    """Contacts, the human's torque tau_e, the measurements and the rows of ``constraints`` at ``state``.

    The measurements (approaching points, contact forces) are taken whatever the constraints,
    so that every run records the same quantities. ``predictor(context)`` gives the pose at
    the end of the step to the constraints that ask for it.
    """
    context = measure_step(state, obstacles, config, predictor)
    rows, torque_rows, diagnostics = safety_inequalities(constraints, context, config.constraints.formulation)
    return SafetyStep(context.tau_external, rows, torque_rows, context.impact, context.contact,
                      context.contacts is not None, diagnostics, context)


def predict_again(step: SafetyStep, constraints: tuple[SafetyConstraint, ...], config: Config,
                  predictor: Callable[[SafetyContext], PredictedPose]) -> SafetyStep:
    """``step`` with its rows rebuilt at the pose ``predictor`` gives; its measurements unchanged."""
    context = step.context
    context.reset_prediction(predictor)
    rows, torque_rows, diagnostics = safety_inequalities(constraints, context, config.constraints.formulation)
    return dataclasses.replace(step, rows=rows, torque_rows=torque_rows, diagnostics=diagnostics)


def _check_scenario(robot: RobotModel, scenario: Scenario) -> None:
    if len(scenario.q0) != robot.nv:
        raise ValueError(f"scenario q0 has {len(scenario.q0)} values, the robot has {robot.nv} joints")


def simulate(
    config: Config,
    scenario: Scenario,
    with_constraints: bool,
    robot: RobotModel | None = None,
) -> Trace:
    """Simulate one scenario for ``config.simulation.duration`` seconds.

    Args:
        config: the study's configuration.
        scenario: start, goal and obstacles.
        with_constraints: add the enabled safety rows to the QP.
        robot: a loaded model to reuse (loaded from ``config.robot`` otherwise).

    Returns:
        The trace; ``status`` is ``"diverged"`` if the state became non-finite or a
        joint exceeded ``simulation.max_joint_velocity``.
    """
    return simulate_many(config, [scenario], with_constraints, robot)[0]


@dataclass
class _Running:
    """Per-scenario quantities of the scenarios still running, one row each (``active[j]``: the
    trace of row j). A scenario that diverges leaves: ``keep`` drops its rows from every array."""

    active: list[int]
    task: ImpedanceTask
    q: np.ndarray  # [rad], (n, nv)
    dq: np.ndarray  # [rad/s], (n, nv)
    tau_prev: np.ndarray  # applied torque of the previous step [N m], (n, nv)
    tau_e: np.ndarray  # the human's contact torque [N m], (n, nv)
    ee: np.ndarray  # end point in world [m], (n, 3)
    ee_jacobian: np.ndarray  # its LOCAL_WORLD_ALIGNED frame Jacobian, (n, 6, nv)
    gravity: np.ndarray  # g(q) [N m], (n, nv)
    ddq: np.ndarray  # [rad/s^2], (n, nv)

    _ROWS = ("q", "dq", "tau_prev", "tau_e", "ee", "ee_jacobian", "gravity", "ddq")

    @staticmethod
    def start(robot: RobotModel, data, scenarios: list[Scenario]) -> _Running:
        count, nv = len(scenarios), robot.nv
        q = np.array([s.q0 for s in scenarios]).reshape(count, nv)
        start = np.array([end_effector_position(robot, data, s.q0) for s in scenarios]).reshape(-1, 3)
        task = ImpedanceTask(start, np.array([s.goal for s in scenarios]).reshape(-1, 3))
        zeros = [np.zeros_like(q) for _ in range(3)]
        return _Running(list(range(count)), task, q, *zeros, np.empty((count, 3)), np.empty((count, 6, nv)),
                        np.empty((count, nv)), np.empty((count, nv)))

    def keep(self, rows: np.ndarray) -> None:
        self.active = [self.active[j] for j in rows]
        for name in self._ROWS:
            setattr(self, name, getattr(self, name)[rows])
        self.task = ImpedanceTask(self.task.start[rows], self.task.goal[rows])


def simulate_many(
    config: Config,
    scenarios: list[Scenario],
    with_constraints: bool,
    robot: RobotModel | None = None,
    constraints: tuple[SafetyConstraint, ...] | None = None,
) -> list[Trace]:
    """Simulate several scenarios in lockstep; trace i is bitwise ``simulate(scenarios[i])``.

    A scenario that diverges leaves the batch; the others go on. The cost of the
    shared arithmetic is paid once per step for the whole batch, so the scenario
    search, with many obstacle-free tries, steps them together. ``constraints``: the
    safety constraints' objects, built from ``config.constraints.safety`` when None (a
    caller that keeps each step's rows passes the built ones wrapped, ``feasibility.py``).

    BLAS and OpenMP run on one thread meanwhile: a product of large row stacks (a human of
    31 spheres) is summed in another order with more threads, and its low bits would then
    depend on the machine and on whether the call runs in a worker process or in this one.
    """
    with threadpool_limits(limits=1):
        return _simulate_lockstep(config, scenarios, with_constraints, robot, constraints)


def _simulate_lockstep(config: Config, scenarios: list[Scenario], with_constraints: bool,
                       robot: RobotModel | None, built: tuple[SafetyConstraint, ...] | None) -> list[Trace]:
    robot = robot or load_robot(config.robot)
    for scenario in scenarios:
        _check_scenario(robot, scenario)
    if not scenarios:
        return []
    data = robot.create_data()
    sim, ctrl, cons = config.simulation, config.controller, config.constraints
    dt, samples, nv, count = sim.dt, sim.samples, robot.nv, len(scenarios)
    # Both arms record the same fields; only the arm with constraints computes them.
    declared = build_constraints(config) if built is None else built
    constraints = declared if with_constraints else ()
    # Only rows at the predicted pose need a predictor and the prediction passes.
    predicting = any(c.predicts for c in constraints)
    limit, eps, speed_limit = robot.torque_limit, ctrl.regularization, sim.max_joint_velocity
    # Each obstacle point carries the config's human: K P spheres, at rest or moving.
    humans = [obstacle_set(config, s) for s in scenarios]
    recorded, traces = allocate_traces(count, samples, nv, [h.count for h in humans], robot.n_links,
                                       constraint_fields(declared))
    # Tasks beyond the paper's end point give every step a QP objective of their own.
    tasks = build_tasks(config, robot)
    tasked = len(tasks) > 1
    # A scenario needs the whole RobotState (M, M^-1, the wire) for its safety rows, for the
    # acceleration QP and for added tasks; free motion of the paper's controller in the torque
    # form needs only the end point.
    needs_state = [len(s.obstacles) > 0 or cons.formulation != "torque" or tasked for s in scenarios]
    solvers = {b: QPSolver(config.solver) for b in range(count) if needs_state[b]}
    no_rows = ConstraintRows.empty(nv, cons.formulation), ConstraintRows.empty(nv, "torque")
    # The end point's linear Jacobian at every sample; the goal quantities follow after the loop.
    ee_jacobian_rec = np.full((samples, count, 3, nv), np.nan)
    simulated = np.full(count, samples)
    run = _Running.start(robot, data, scenarios)
    starts = [task_start(robot, data, s.q0) for s in scenarios] if tasked else []
    started = time.perf_counter()

    for k in range(samples):
        t = k * dt
        n = len(run.active)
        # Row k of every scenario, or of those still running.
        at = k if n == count else (k, run.active)
        for j in range(n):
            # The controller's inputs come from the same calls with or without obstacles.
            run.ee[j], run.ee_jacobian[j], run.gravity[j] = end_point_terms(robot, data, run.q[j])
        tau_star = impedance_torque(run.ee, run.ee_jacobian, run.dq, run.gravity, run.task, t, ctrl, limit)[1]
        # The QP's torque without rows: tau*/(1 + eps), or with added tasks their objective's minimiser.
        free = tau_star / (1.0 + eps)
        states: dict[int, tuple[RobotState, ConstraintRows, ConstraintRows]] = {}
        steps: dict[int, SafetyStep] = {}
        objectives: dict[int, Objective] = {}
        for j, b in enumerate(run.active):
            if needs_state[b]:
                state = compute_state(robot, data, run.q[j], run.dq[j])
                if tasked:
                    context = TaskContext(state, end_point_rotation(robot, data, run.q[j]), tau_star[j], eps, starts[b])
                    objectives[j] = task_objective(tasks, context)
                    free[j] = objective_qp(objectives[j], no_rows[1]).unconstrained_minimizer()
                rows = no_rows
                if len(scenarios[b].obstacles):
                    # The pose at the end of the step is predicted under the QP's torque without rows.
                    predictor = partial(predict_pose, robot, data, tau=free[j]) if predicting else None
                    steps[j] = step = safety_step(state, humans[b].at(t, dt), config, constraints, predictor)
                    rows, run.tau_e[j] = (step.rows, step.torque_rows), step.tau_external
                states[j] = (state, *rows)

        qp_inputs = (tau_star, free, objectives)
        tau_qp, qp_status, qp_rows = _solve_qps(config, states, qp_inputs, run, solvers, limit)
        if predicting and steps and cons.prediction_passes > 1:
            _predict_again_and_solve(config, constraints, steps, states, (tau_qp, qp_status, qp_rows), qp_inputs, run,
                                     solvers, robot, data)
        for j, step in steps.items():
            _record_diagnostics(traces[run.active[j]].arrays, k, step, run.tau_prev[j])
        tau = np.minimum(np.maximum(tau_qp, -limit), limit)
        slack = _slack(states, tau) if states else 0.0
        applied = (tau + run.tau_e) - robot.friction(run.dq)
        for j in range(n):
            run.ddq[j] = forward_dynamics(robot, data, run.q[j], run.dq[j], applied[j])

        for name, value in (("q", run.q), ("dq", run.dq), ("ddq", run.ddq), ("tau_des", tau_star),
                            ("tau_qp", tau_qp), ("tau", tau), ("tau_contact", run.tau_e),
                            ("qp_status", qp_status), ("qp_rows", qp_rows), ("qp_slack", slack), ("ee", run.ee)):
            recorded[name][at] = value
        ee_jacobian_rec[at] = run.ee_jacobian[:, :3]

        if k == samples - 1:
            break  # the state after the last sample is not recorded, nor judged
        dq_next = run.dq + dt * run.ddq
        run.tau_prev = tau
        # NaN compares false, so one test catches both a non-finite and a runaway state.
        if not np.abs(dq_next).max() <= speed_limit:
            fastest = np.abs(dq_next).max(axis=1)
            running = fastest <= speed_limit
            for j in np.flatnonzero(~running):
                _mark_diverged(traces[run.active[j]], fastest[j], speed_limit, t)
                simulated[run.active[j]] = k + 1
            keep = np.flatnonzero(running)
            if not len(keep):
                break
            run.keep(keep)
            dq_next = dq_next[keep]
        run.q = run.q + dt * run.dq + (0.5 * dt * dt) * run.ddq
        run.dq = dq_next

    # Wall time per scenario-step of the batch: what a step costs as the study runs it.
    step_seconds = (time.perf_counter() - started) / int(simulated.sum())
    _record_goal(recorded, ee_jacobian_rec, np.array([s.goal for s in scenarios]).reshape(-1, 3))
    sc = config.scenarios
    for trace, steps_done in zip(traces, simulated):
        trace.extra["step_seconds"] = step_seconds
        arr = trace.arrays
        arr["t"][:steps_done] = np.arange(steps_done) * dt
        trace.goal_reached = trace.status == "completed" and reached_goal(
            arr["goal_error"], arr["goal_velocity"], sc.success_tolerance, sc.success_velocity, sc.success_samples
        )
    return traces


def _predict_again_and_solve(config, constraints, steps, states, solution, qp_inputs, run, solvers, robot,
                             data) -> None:
    """Rows built at a predicted pose: predict again under the torque the step will apply and solve again,
    until it is the torque the pose was predicted under (the pose is then q_k+1 itself), at most
    ``constraints.prediction_passes`` solves in all. The applied torque is the QP's, clipped to the torque
    limit with ``torque_limit: clip``. Updates ``steps``, ``states`` and ``solution`` = (tau_qp, qp_status,
    qp_rows) in place; ``qp_inputs`` are those of ``_solve_qps``, whose minimisers without rows are the
    torques of the first prediction."""
    tau_qp, qp_status, qp_rows = solution
    limit, clip = robot.torque_limit, config.constraints.torque_limit == "clip"
    reference = qp_inputs[1].copy()
    again = [j for j, step in steps.items() if step.context.prediction_used]
    for _ in range(config.constraints.prediction_passes - 1):
        applied = np.minimum(np.maximum(tau_qp, -limit), limit) if clip else tau_qp.copy()
        again = [j for j in again if np.abs(applied[j] - reference[j]).max() > PREDICTION_TOL]
        if not again:
            return
        for j in again:
            reference[j] = applied[j]
            steps[j] = predict_again(steps[j], constraints, config, partial(predict_pose, robot, data, tau=applied[j]))
            states[j] = (states[j][0], steps[j].rows, steps[j].torque_rows)
        solved = _solve_qps(config, {j: states[j] for j in again}, qp_inputs, run, solvers, limit)
        for j in again:
            tau_qp[j], qp_status[j], qp_rows[j] = solved[0][j], solved[1][j], solved[2][j]


def _slack(states: dict[int, tuple[RobotState, ConstraintRows, ConstraintRows]], tau: np.ndarray) -> np.ndarray:
    """qp_slack of every running scenario: the largest violation [N m] of its torque rows by the applied ``tau``."""
    slack = np.zeros(len(tau))
    for j, (_, _, torque_rows) in states.items():
        if torque_rows.count:
            violation = torque_rows.largest_violation(tau[j])
            slack[j] = violation if violation > SLACK_ROUNDOFF else 0.0
    return slack


def _solve_qps(
    config: Config,
    states: dict[int, tuple[RobotState, ConstraintRows, ConstraintRows]],
    qp_inputs: tuple[np.ndarray, np.ndarray, dict[int, Objective]],
    run: _Running,
    solvers: dict[int, QPSolver],
    limit: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | int, np.ndarray | int]:
    """tau_qp [N m] (n, nv) of every running scenario, with its QP status and row count.

    ``qp_inputs`` = (tau*, the QP's minimisers without rows, the added tasks' objectives by row j).
    Without rows the torque QP's minimiser is its closed form (tau*/(1 + eps) for the paper's
    task alone), inside the torque limits when tau* alone is, since tau* is clipped; the
    scenarios in ``states`` (row j -> its state and safety rows in the QP's variable and on the
    torque) that have a QP to solve are solved one by one, each with its own solver. With
    ``constraints.torque_limit: qp`` the limits are rows of the QP; with ``constraints.correction_metric:
    inertia`` the end-point term of the objective is weighed by ``qp.inertia_metric`` of the state.
    """
    ctrl, cons = config.controller, config.constraints
    torque_form, eps = cons.formulation == "torque", ctrl.regularization
    inertia, weight = cons.correction_metric == "inertia", end_point_weight(eps)
    tau_star, free, objectives = qp_inputs
    if not states:
        return free, int(QPStatus.SOLVED), 0
    tau_qp = free.copy()
    qp_status, qp_rows = np.full(len(tau_star), int(QPStatus.SOLVED)), np.zeros(len(tau_star), dtype=int)
    for j, (state, rows, _) in states.items():
        objective = objectives.get(j)
        # Added tasks can ask for more than the torque limit: with the limit inside the QP they need it.
        if torque_form and rows.count == 0 and (objective is None or cons.torque_limit == "clip"):
            continue
        solver = solvers[run.active[j]]
        offset = None if torque_form else state.gamma - run.tau_e[j]
        objective = end_point_objective(tau_star[j], eps) if objective is None else objective
        metric = inertia_metric(state.mass_matrix_inv) if inertia else None
        if torque_form:
            qp = objective_qp(objective, rows, metric=metric, metric_weight=weight)
        else:
            qp = objective_qp(objective, rows, state.mass_matrix, offset, metric, weight)
        if cons.torque_limit == "qp":
            box = _torque_box(tuple(limit))
            box = box if torque_form else box.in_acceleration(state.mass_matrix, offset)
            x, status = solver.solve_within(qp, box, cons.slack_penalty)
        else:
            x, status = solver.solve(qp)
        tau_qp[j] = x if torque_form else state.mass_matrix @ x + offset
        if not status.usable:
            tau_qp[j] = fallback_torque(state, ctrl, limit)
        qp_status[j], qp_rows[j] = status, rows.count
    return tau_qp, qp_status, qp_rows


@functools.lru_cache(maxsize=None)
def _torque_box(limit: tuple[float, ...]) -> ConstraintRows:
    """-tau_max <= tau <= tau_max as torque rows, ``limit`` [N m] per joint: one shared instance per limits,
    read-only."""
    eye = np.eye(len(limit))
    return ConstraintRows(read_only(np.vstack([eye, -eye])), read_only(np.array(limit + limit, dtype=float)), "torque")


def _record_goal(recorded: dict[str, np.ndarray], ee_jacobian: np.ndarray, goal: np.ndarray) -> None:
    """goal_error = |goal - p_x| [m] and goal_velocity = (goal - p_x) . J_x,v dq / goal_error [m/s]
    (0 at the goal) of every recorded sample, (S, B); NaN where nothing was simulated.

    ``ee_jacobian`` is J_x,v of every sample, (S, B, 3, n). Fixed-order elementwise sums, as
    everywhere in the lockstep loop, so that a trace does not depend on its batch.
    """
    to_goal = goal - recorded["ee"]
    velocity = matrix_times(ee_jacobian, recorded["dq"])
    x, y, z = to_goal[..., 0], to_goal[..., 1], to_goal[..., 2]
    error = np.sqrt(x * x + y * y + z * z)
    toward = x * velocity[..., 0] + y * velocity[..., 1] + z * velocity[..., 2]
    recorded["goal_error"][:] = error
    recorded["goal_velocity"][:] = np.divide(toward, error, out=np.where(np.isnan(error), np.nan, 0.0), where=error > 0)


def _mark_diverged(trace: Trace, fastest: float, speed_limit: float, t: float) -> None:
    trace.status = "diverged"
    trace.message = (
        f"non-finite state after t = {t:.4f} s" if not np.isfinite(fastest) else
        f"joint speed {fastest:.6g} rad/s exceeds simulation.max_joint_velocity "
        f"({speed_limit} rad/s) after t = {t:.4f} s"
    )


def _record_diagnostics(arr: dict, k: int, step: SafetyStep, tau_prev: np.ndarray) -> None:
    idiag, fdiag = step.impact, step.contact
    arr["approach_energy"][k] = idiag.energy
    arr["approach_energy_limit"][k] = idiag.limit
    arr["approach_distance"][k] = idiag.distance
    arr["approach_velocity"][k] = idiag.velocity
    arr["approach_mass"][k] = idiag.mass
    arr["approach_jacobian_norm"][k] = idiag.jacobian_norm
    arr["approach_link"][k] = idiag.link
    arr["approach_s"][k] = idiag.s
    for name, value in step.diagnostics.items():
        arr[name][k] = value
    if not step.in_contact:
        return  # the contact fields are NaN (and 0) from the allocation, as without a contact
    # The force checked at k is the one of the torque applied over the previous step.
    arr["contact_force"][k] = fdiag.force(tau_prev)
    arr["contact_distance"][k] = fdiag.distance
    arr["contact_degenerate"][k] = fdiag.degenerate
