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
    """One reaching task: end point from ``start`` to ``goal`` (world, [m])."""

    start: np.ndarray
    goal: np.ndarray

    def spring_end(self, t: float, approach_time: float) -> np.ndarray:
        """p_f(t) [m] (eq. 46)."""
        if t >= approach_time:
            return self.goal
        return self.start + (t / approach_time) * (self.goal - self.start)


def task_torque(
    state: RobotState, task: ImpedanceTask, t: float, ctrl: ControllerConfig, torque_limit: float
) -> tuple[np.ndarray, np.ndarray]:
    """Controller torques at time t [s].

    Returns:
        (tau_t, tau*) [N m]: the impedance torque and its clipped version, the QP target.
    """
    p_x = state.points[-1]
    force = ctrl.stiffness * (task.spring_end(t, ctrl.approach_time) - p_x)
    tau_spring = state.point_jacobians[-1].T @ force
    if ctrl.spring_wrench == "paper_code":
        tau_spring = tau_spring + state.ee_angular_jacobian.T @ np.cross(p_x, force)
    tau_t = tau_spring - ctrl.damping * state.dq + state.gravity
    return tau_t, np.minimum(np.maximum(tau_t, -torque_limit), torque_limit)


def fallback_torque(state: RobotState, ctrl: ControllerConfig, torque_limit: float) -> np.ndarray:
    """Safe-stop torque used when the QP fails: gravity compensation plus joint damping [N m]."""
    return np.clip(state.gravity - ctrl.damping * state.dq, -torque_limit, torque_limit)
