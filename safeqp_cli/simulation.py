"""The time-stepping loop: controller -> safety rows -> QP -> torque limit -> dynamics.

Each step k (paper Sec. VI-A, eq. 19-21):

    ddq_k    = M^-1 (tau_k + tau_e,k - gamma_k)
    dq_k+1   = dq_k + dt ddq_k
    q_k+1    = q_k + dt dq_k + dt^2/2 ddq_k

with tau_k the QP solution clipped to +-tau_max (eq. 53; deliberately not a QP bound).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import Config
from .controller import ImpedanceTask, fallback_torque, task_torque
from .geometry import wire_nearest
from .human import any_contact, contacts_from_nearest, human_reaction
from .qp import QPSolver, acceleration_qp
from .robot import RobotModel, RobotState, compute_state, end_effector_position, load_robot
from .safety import ConstraintRows, ContactDiagnostics, ImpactDiagnostics, contact_force_rows
from .safety.impact import impact_rows_at
from .scenarios import Scenario
from .trace import Trace, reached_goal


@dataclass
class SafetyStep:
    """Contact torque, safety rows and diagnostics of one step with obstacles."""

    tau_external: np.ndarray
    rows: ConstraintRows
    impact: ImpactDiagnostics
    contact: ContactDiagnostics


def safety_step(state: RobotState, obstacles: np.ndarray, config: Config, use_impact: bool, use_force: bool) -> SafetyStep:
    """Contacts, the human's torque tau_e and the enabled safety rows at ``state``.

    Diagnostics are computed whether or not the rows are used, so that both arms of
    a study record the same quantities.
    """
    cons = config.constraints
    nv, radius = len(state.dq), config.human.radius
    # Contacts and approaching points share the per-link nearest points.
    nearest = wire_nearest(state.points, state.point_velocities, obstacles)
    if any_contact(nearest.links, radius):
        contacts = contacts_from_nearest(state, nearest.links, radius)
        tau_e, _ = human_reaction(state, contacts, config.human)
        force, fdiag = contact_force_rows(
            state, contacts, tau_e, config.limits.force_safe, cons.formulation, cons.degenerate_jacobian_norm
        )
    else:
        # Most steps: what find_contacts, human_reaction and contact_force_rows give without
        # a contact (no torque, no rows, NaN diagnostics), without building empty Contacts.
        tau_e = np.zeros(nv)
        force = ConstraintRows.empty(nv, cons.formulation)
        fdiag = ContactDiagnostics.none((len(nearest.links), len(state.points) - 1), nv)
    impact, idiag = impact_rows_at(
        state, nearest.approaches, tau_e, config.simulation.dt, config.limits, cons.formulation
    )
    rows = ConstraintRows.empty(nv, cons.formulation)
    if use_impact:
        rows = rows.stack(impact)
    if use_force:
        rows = rows.stack(force)
    return SafetyStep(tau_e, rows, idiag, fdiag)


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
    robot = robot or load_robot(config.robot)
    _check_scenario(robot, scenario)
    data = robot.create_data()
    sim, ctrl, cons = config.simulation, config.controller, config.constraints
    dt, samples, nv = sim.dt, sim.samples, robot.nv
    obstacles = scenario.obstacles
    n_obstacles = len(obstacles)
    trace = Trace.allocate(samples, nv, n_obstacles, robot.n_links)
    arr = trace.arrays
    use_impact = with_constraints and cons.enabled_impact
    use_force = with_constraints and cons.enabled_force
    formulation = cons.formulation
    limit = robot.torque_limit

    q = scenario.q0.copy()
    dq = np.zeros(nv)
    task = ImpedanceTask(end_effector_position(robot, data, q), scenario.goal)
    tau_prev = np.zeros(nv)
    tau_e = np.zeros(nv)
    no_rows = ConstraintRows.empty(nv, formulation)
    solver = QPSolver(config.solver)
    speed_limit = sim.max_joint_velocity
    # Views of the trace arrays, filled one row per sample.
    t_rec, q_rec, dq_rec, ddq_rec = arr["t"], arr["q"], arr["dq"], arr["ddq"]
    tau_des_rec, tau_qp_rec, tau_rec, tau_e_rec = arr["tau_des"], arr["tau_qp"], arr["tau"], arr["tau_contact"]
    ee_rec, err_rec, vel_rec = arr["ee"], arr["goal_error"], arr["goal_velocity"]
    status_rec, rows_rec = arr["qp_status"], arr["qp_rows"]

    for k in range(samples):
        t = k * dt
        # Free motion needs only the end point; the safety geometry needs the whole wire.
        state = compute_state(robot, data, q, dq, wire=n_obstacles > 0)
        ee = state.points[-1]
        to_goal = task.goal - ee
        goal_error = math.sqrt(to_goal @ to_goal)
        err_rec[k] = goal_error
        vel_rec[k] = to_goal @ state.point_velocities[-1] / goal_error if goal_error > 0 else 0.0

        rows = no_rows
        if n_obstacles:
            step = safety_step(state, obstacles, config, use_impact, use_force)
            rows, tau_e = step.rows, step.tau_external
            _record_diagnostics(arr, k, step.impact, step.contact, tau_prev)

        _, tau_star = task_torque(state, task, t, ctrl, limit)
        gamma = state.gamma
        if formulation == "torque":
            tau_qp, status = solver.solve_torque(tau_star, ctrl.regularization, rows)
        else:
            offset = gamma - tau_e
            x, status = solver.solve(acceleration_qp(tau_star, ctrl.regularization, state.mass_matrix, offset, rows))
            tau_qp = state.mass_matrix @ x + offset
        if not status.usable:
            tau_qp = fallback_torque(state, ctrl, limit)
        tau = np.minimum(np.maximum(tau_qp, -limit), limit)
        ddq = state.mass_matrix_inv @ (tau + tau_e - gamma)

        t_rec[k] = t
        q_rec[k] = q
        dq_rec[k] = dq
        ddq_rec[k] = ddq
        tau_des_rec[k] = tau_star
        tau_qp_rec[k] = tau_qp
        tau_rec[k] = tau
        tau_e_rec[k] = tau_e
        ee_rec[k] = ee
        status_rec[k] = status
        rows_rec[k] = rows.count

        if k == samples - 1:
            break  # the state after the last sample is not recorded, nor judged
        dq_next = dq + dt * ddq
        # NaN compares false, so one test catches both a non-finite and a runaway state.
        fastest = np.abs(dq_next).max()
        if not fastest <= speed_limit:
            trace.status = "diverged"
            trace.message = (
                f"non-finite state after t = {t:.4f} s" if not np.isfinite(fastest) else
                f"joint speed {fastest:.6g} rad/s exceeds simulation.max_joint_velocity "
                f"({speed_limit} rad/s) after t = {t:.4f} s"
            )
            break
        q = q + dt * dq + (0.5 * dt * dt) * ddq
        dq, tau_prev = dq_next, tau

    sc = config.scenarios
    trace.goal_reached = trace.status == "completed" and reached_goal(
        arr["goal_error"], arr["goal_velocity"], sc.success_tolerance, sc.success_velocity, sc.success_samples
    )
    return trace


def _record_diagnostics(arr: dict, k: int, idiag, fdiag, tau_prev: np.ndarray) -> None:
    arr["approach_energy"][k] = idiag.energy
    arr["approach_energy_limit"][k] = idiag.limit
    arr["approach_distance"][k] = idiag.distance
    arr["approach_velocity"][k] = idiag.velocity
    arr["approach_mass"][k] = idiag.mass
    arr["approach_jacobian_norm"][k] = idiag.jacobian_norm
    arr["approach_link"][k] = idiag.link
    arr["approach_s"][k] = idiag.s
    # The force checked at k is the one of the torque applied over the previous step.
    arr["contact_force"][k] = fdiag.force(tau_prev)
    arr["contact_distance"][k] = fdiag.distance
    arr["contact_degenerate"][k] = fdiag.degenerate
