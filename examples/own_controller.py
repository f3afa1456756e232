"""safeqp's safety constraints in a controller of your own.

A joint-space PD controller with gravity compensation drives the paper's arm from a start to a goal
configuration; a point of the human sits on its path. Every control step, the torque it asks for is
corrected by a QP under the safety constraints of a safeqp config (by default ``configs/safest.yaml``,
the combination that holds the limits; ``configs/paper.yaml`` gives the paper's two rows) and the
torque limits, and the arm is stepped with Pinocchio's forward dynamics. Only the controller, the
integration and the loop are this script's; the rows, the QP and the human's reaction are safeqp's.

    python examples/own_controller.py [CONFIG] [--no-constraints]

It prints the largest E_imp / E_lim and F / F_safe met, and how far from its goal the arm ended.
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import numpy as np

from safeqp_cli import compute_state, load_config, load_robot
from safeqp_cli.qp import QPSolver, objective_qp, safety_inequalities
from safeqp_cli.robot import forward_dynamics, wire_points
from safeqp_cli.safety import build_constraints, measure_step, predict_pose
from safeqp_cli.safety.rows import ConstraintRows

ROOT = Path(__file__).resolve().parents[1]
Q_START = np.array([1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516])  # [rad]
Q_GOAL = np.array([-0.2, 1.2, 0.4, -1.2, 0.3, 1.5])  # [rad]
KP, KD = 400.0, 160.0  # the PD gains (joint 1 near critical damping) [N m/rad], [N m s/rad]
DURATION = 3.0  # [s]
#: Where the human stands: the point at s along link LINK (1-based, p_LINK -> p_LINK+1) of the free motion at t [s].
HUMAN_T, HUMAN_LINK, HUMAN_S = 0.4, 4, 0.5


def pd_torque(state, q_goal: np.ndarray) -> np.ndarray:
    """Your controller: tau = Kp (q_goal - q) - Kd dq + g(q) [N m]."""
    return KP * (q_goal - state.q) - KD * state.dq + state.gravity


def step(robot, data, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Your integrator: the explicit step q + dt dq + dt^2/2 ddq, dq + dt ddq of Pinocchio's ddq (ABA)."""
    ddq = forward_dynamics(robot, data, q, dq, tau - robot.friction(dq))
    return q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq


def human_on_path(robot, data, dt: float) -> np.ndarray:
    """The human's point [m], world, (1, 3): on the arm's own path without a human, so that the arm meets it."""
    q, dq = Q_START.copy(), np.zeros(robot.nv)
    for _ in range(round(HUMAN_T / dt)):
        tau = np.clip(pd_torque(compute_state(robot, data, q, dq), Q_GOAL), -robot.torque_limit, robot.torque_limit)
        q, dq = step(robot, data, q, dq, tau, dt)
    p = wire_points(robot, data, q)
    return (p[HUMAN_LINK - 1] + HUMAN_S * (p[HUMAN_LINK] - p[HUMAN_LINK - 1]))[None, :]


def run(config_path: Path = ROOT / "configs" / "safest.yaml", constrained: bool = True) -> dict[str, float]:
    """Simulate DURATION seconds; returns the worst ratios met and the final joint error [rad]."""
    config = load_config(config_path)
    robot = load_robot(config.robot)
    data = robot.create_data()
    constraints = build_constraints(config) if constrained else ()
    solver = QPSolver(config.solver)
    limit = robot.torque_limit
    eye = np.eye(robot.nv)
    torque_box = ConstraintRows(np.vstack([eye, -eye]), np.concatenate([limit, limit]), "torque")
    dt = config.simulation.dt
    human = human_on_path(robot, data, dt)
    q, dq = Q_START.copy(), np.zeros(robot.nv)
    tau_prev = np.zeros(robot.nv)
    worst_energy = worst_force = 0.0
    for _ in range(round(DURATION / dt)):
        state = compute_state(robot, data, q, dq)
        tau_nominal = np.clip(pd_torque(state, Q_GOAL), -limit, limit)
        # The safety rows at this state, with the pose at the end of the step predicted under your torque.
        context = measure_step(state, human, config, partial(predict_pose, robot, data, tau=tau_nominal))
        _, rows, _ = safety_inequalities(constraints, context, "torque")
        # min 1/2 |tau - tau_nominal|^2 under the rows and |tau| <= tau_max (the rows softened if need be).
        qp = objective_qp((1.0, -tau_nominal), rows)
        tau, status = solver.solve_within(qp, torque_box, config.constraints.slack_penalty)
        if not status.usable:
            tau = tau_nominal
        # What the limits judge at this sample: the approaching point's energy, the force of last step's torque.
        impact = context.impact
        ratios = impact.energy / impact.limit
        if np.isfinite(ratios).any():
            worst_energy = max(worst_energy, float(np.nanmax(ratios)))
        if context.contacts is not None:  # a link within the contact radius
            worst_force = max(worst_force, float(np.nanmax(context.contact.force(tau_prev))) / config.limits.force_safe)
        q, dq = step(robot, data, q, dq, tau + context.tau_external, dt)  # tau_e: the human pushes back
        tau_prev = tau
    return {"energy_ratio": worst_energy, "force_ratio": worst_force,
            "goal_error_rad": float(np.abs(Q_GOAL - q).max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("config", nargs="?", type=Path, default=ROOT / "configs" / "safest.yaml",
                        help="the safeqp config whose constraints.safety correct the torque (default: safest.yaml)")
    parser.add_argument("--no-constraints", action="store_true", help="the controller alone, for comparison")
    args = parser.parse_args()
    result = run(args.config, not args.no_constraints)
    print(f"largest E_imp / E_lim {result['energy_ratio']:.3f}, largest F / F_safe {result['force_ratio']:.3f}, "
          f"final joint error {result['goal_error_rad']:.4f} rad")


if __name__ == "__main__":
    main()
