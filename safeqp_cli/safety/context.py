"""What every safety constraint of one step reads: the state, the obstacles, the shared geometry.

``SafetyContext`` is built once per step by ``measure_step``, which also takes the
measurements that Tables I and II judge (the approaching point's E_imp and E_lim, the
contact force): those are recorded in every run, with or without constraints, whatever
the constraints are. Quantities needed by several constraints (M^-1 (tau_e - gamma), the
pose predicted for the end of the step) are computed on first use and kept for the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..geometry import WireNearest, wire_nearest
from ..robot import RobotModel, RobotState, pose_state
from .rows import ConstraintRows, Formulation, check_formulation

if TYPE_CHECKING:
    from ..human import Contacts
    from ..obstacles import Obstacles
    from .contact import ContactDiagnostics
    from .impact import ImpactDiagnostics


@dataclass(frozen=True)
class PredictedPose:
    """The state predicted for the end of the step (``robot.pose_state``: kinematics and M^-1) and its
    nearest points to the obstacles (``nearest.links``; no approaching points)."""

    state: RobotState
    nearest: WireNearest


@dataclass
class SafetyContext:
    """Inputs of the safety constraints at step k.

    Attributes:
        state: robot state at step k.
        obstacles: the human's spheres at step k (``obstacles.Obstacles``: centres, radii, velocities
            and each one's limits); None only for a context built without obstacles.
        nearest: per-link nearest points and approaching points of the links (``geometry.wire_nearest``).
        contacts: links within the contact radius (``human.Contacts``), None without contact.
        tau_external: tau_e, joint torque of the human's contact forces [N m], (nv,).
        dt: time step [s].
        impact: the approaching points' measurement (``impact.measure_approach``).
        contact: the contacts' measurement, None without contact.
        predictor: ``predictor(context)`` computes the ``PredictedPose`` (set by the simulation loop;
            a function of the context rather than a closure over it, so that a context is no
            reference cycle for the garbage collector to find at every step).
    """

    state: RobotState
    obstacles: Obstacles | None
    nearest: WireNearest | None
    contacts: Contacts | None
    tau_external: np.ndarray
    dt: float
    impact: ImpactDiagnostics
    contact: ContactDiagnostics | None = None
    predictor: Callable[[SafetyContext], PredictedPose] | None = None
    _free_acceleration: np.ndarray | None = field(default=None, repr=False)
    _predicted: PredictedPose | None = field(default=None, repr=False)

    @property
    def free_acceleration(self) -> np.ndarray:
        """M^-1 (tau_e - gamma) [rad/s^2]: the acceleration of this step without actuator torque."""
        if self._free_acceleration is None:
            self._free_acceleration = self.state.mass_matrix_inv @ (self.tau_external - self.state.gamma)
        return self._free_acceleration

    def predicted(self) -> PredictedPose:
        """The pose at the end of this step under the controller's torque (computed once)."""
        if self._predicted is None:
            if self.predictor is None:
                raise ValueError("this context has no predictor (SafetyContext.predictor)")
            self._predicted = self.predictor(self)
        return self._predicted

    @property
    def prediction_used(self) -> bool:
        """Whether a constraint read the predicted pose at this step."""
        return self._predicted is not None

    def reset_prediction(self, predictor: Callable[[SafetyContext], PredictedPose]) -> None:
        """Predict the end of the step anew with ``predictor`` (e.g. under the torque the QP chose)."""
        self.predictor, self._predicted = predictor, None

    def in_formulation(self, rows: ConstraintRows, formulation: Formulation) -> ConstraintRows:
        """Torque rows expressed in the QP's decision variable."""
        check_formulation(formulation)
        if formulation == "torque":
            return rows
        return rows.in_acceleration(self.state.mass_matrix, self.state.gamma - self.tau_external)


def predict_pose(robot: RobotModel, data, context: SafetyContext, tau: np.ndarray) -> PredictedPose:
    """The state after one explicit step (paper eq. 19-21) under the actuator torque ``tau`` [N m].

    q_k+1 = q + dt dq + dt^2/2 ddq and dq_k+1 = dq + dt ddq with ddq = M^-1 (tau + tau_e - gamma).
    The torque actually applied differs from ``tau`` by what the QP changes; that moves q_k+1 by
    dt^2/2 M^-1 (tau_applied - tau), second order in dt.
    """
    state, dt = context.state, context.dt
    ddq = state.mass_matrix_inv @ tau + context.free_acceleration
    q_next = state.q + dt * state.dq + (0.5 * dt * dt) * ddq
    predicted = pose_state(robot, data, q_next, state.dq + dt * ddq)
    # The rows at that pose need its nearest points only: which parts approach depends on the torque.
    # A moving obstacle is taken where its path has it then (Obstacles.after).
    obstacles = context.obstacles.after(dt)
    return PredictedPose(predicted, wire_nearest(predicted.points, predicted.point_velocities, obstacles.centers,
                                                 approach=False, radii=predicted.radii, obstacle_radii=obstacles.radii))
