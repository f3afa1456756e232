"""Task controller: Cartesian impedance on the end point with gravity compensation (paper eq. 42-46).

The spring end p_f(t) moves on a straight line from the initial end-effector
position to the goal over T*, then stays (eq. 46). Its orientation is the
end-effector's own and only K_t is non-zero (eq. 44), so the spring is a pure
force F = K_t (p_f - p_x) at the end point:

    tau_S = J_{x,v}^T F,    tau_t = tau_S - B dq + g(q),    tau* = clip(tau_t, -tau_max, tau_max)

``spring_wrench="paper_code"`` reproduces the paper's MATLAB pairing of the wrench
about the world origin with the point-velocity Jacobian, which adds J_{x,w}^T (p_x x F).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ControllerConfig
from .robot import RobotState


@dataclass(frozen=True)
class ImpedanceTask:
    """Reaching tasks: end point from ``start`` to ``goal`` (world, [m]), (3,) or (B, 3) for B robots."""

    start: np.ndarray
    goal: np.ndarray

    def spring_end(self, t: float, approach_time: float) -> np.ndarray:
        """p_f(t) [m] (eq. 46)."""
        if t >= approach_time:
            return self.goal
        return self.start + (t / approach_time) * (self.goal - self.start)


def transpose_times(jacobian: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """J^T v for J (..., 3, n) and v (..., 3), as a fixed-order sum of elementwise products.

    Unlike a matrix product, whose summation order depends on the BLAS kernel chosen
    for the shape, this gives every robot of a batch the bits it gets alone: the
    scenario search steps many robots at once and must reproduce each one's run.
    """
    terms = jacobian * vector[..., None]
    out = terms[..., 0, :]
    for i in range(1, jacobian.shape[-2]):
        out = out + terms[..., i, :]
    return out


def matrix_times(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """A v for A (..., m, n) and v (..., n), as fixed-order elementwise sums (see ``transpose_times``)."""
    return transpose_times(np.swapaxes(matrix, -1, -2), vector)


def impedance_torque(
    ee_position: np.ndarray,
    ee_jacobian: np.ndarray,
    dq: np.ndarray,
    gravity: np.ndarray,
    task: ImpedanceTask,
    t: float,
    ctrl: ControllerConfig,
    torque_limit: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Controller torques at time t [s] of one robot, or of B robots stacked on a leading axis.

    Args:
        ee_position: p_x, end point in world [m], (..., 3).
        ee_jacobian: LOCAL_WORLD_ALIGNED frame Jacobian of the end point, linear rows 0..2 and
            angular rows 3..5 (the latter used only by the paper-code spring), (..., 6, n).
        dq: joint velocities [rad/s], (..., n).
        gravity: g(q) [N m], (..., n).

    Returns:
        (tau_t, tau*) [N m]: the impedance torque and its clipped version, the QP target.
    """
    force = ctrl.stiffness * (task.spring_end(t, ctrl.approach_time) - ee_position)
    tau_spring = transpose_times(ee_jacobian[..., :3, :], force)
    if ctrl.spring_wrench == "paper_code":
        tau_spring = tau_spring + transpose_times(ee_jacobian[..., 3:, :], np.cross(ee_position, force))
    tau_t = tau_spring - ctrl.damping * dq + gravity
    return tau_t, np.minimum(np.maximum(tau_t, -torque_limit), torque_limit)


def task_torque(
    state: RobotState, task: ImpedanceTask, t: float, ctrl: ControllerConfig, torque_limit: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``impedance_torque`` at ``state``: (tau_t, tau*) [N m]."""
    jacobian = np.concatenate([state.point_jacobians[-1], state.ee_angular_jacobian])
    return impedance_torque(state.points[-1], jacobian, state.dq, state.gravity, task, t, ctrl, torque_limit)


def fallback_torque(state: RobotState, ctrl: ControllerConfig, torque_limit: np.ndarray) -> np.ndarray:
    """Safe-stop torque used when the QP fails: gravity compensation plus joint damping [N m]."""
    return np.clip(state.gravity - ctrl.damping * state.dq, -torque_limit, torque_limit)
