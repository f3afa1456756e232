"""The controller's tasks: each contributes its term to the QP objective on the actuator torque.

    min_tau  sum_i (1/2 tau^T H_i tau + c_i^T tau)    s.t. the safety rows (qp.py)

A task is an object with ``compute_qp_objective(context) -> (H, c)`` (pink's
``Task.compute_qp_objective`` is the model, here in the torque tau [N m] rather than the joint
velocity); ``qp.task_objective`` alone stacks the terms, as ``qp.safety_inequalities`` stacks
the rows. The paper's end-point task is always the first:

    ||tau* - tau||^2 + eps ||tau||^2        H = 2 (1 + eps) I,  c = -2 tau*

with tau* the impedance controller's torque (controller.py). Its minimiser is
tau_0 = tau*/(1 + eps). Every task added by ``controller.tasks`` has a desired joint torque tau_i
of its own (a spring-damper) and acts in the end point's null space:

    w_i ||P (tau - tau_0 - N^T tau_i)||^2   H = 2 w_i P,  c = -2 w_i P (tau_0 + N^T tau_i)

N^T = I - J^T Lambda J M^-1 is the dynamically consistent null-space projector of the end
point's J = J_v (Lambda = (J M^-1 J^T)^-1), P the orthogonal projector onto the torques that do
not accelerate the end point (J M^-1 P = 0). Every added term's Hessian lies in that subspace,
so the end point's acceleration at the unconstrained optimum is exactly that of tau_0, and
that optimum is tau_0 + sum_i w_i N^T tau_i / (1 + eps + sum_i w_i) (docs/method.md derives it).

Jacobians: J_v and J_w are rows 0..2 and 3..5 of the end point's LOCAL_WORLD_ALIGNED frame
Jacobian (its origin's velocity and the frame's angular velocity, both in world axes), as
``robot.compute_state`` gives them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, Union

import numpy as np
import pinocchio as pin

from .config import Config, OrientationTaskConfig, PostureTaskConfig
from .robot import RobotModel, RobotModelError, RobotState

#: A term 1/2 x^T H x + c^T x of the objective: (H, c). H as a float h means h I, which keeps the
#: paper's objective on its closed form (qp.QuadraticProgram.identity_scale).
Objective = tuple[Union[float, np.ndarray], np.ndarray]

#: Singular values of J M^-1 below this fraction of its largest are treated as lost: near a singular
#: end-point Jacobian the projectors change rank (the end point cannot accelerate that way, so the
#: direction joins the null space) instead of dividing by a vanishing value. J M^-1 J^T scales as
#: the square of J and gets the square of this threshold.
SINGULAR_RCOND = 1e-6


def end_point_objective(tau_star: np.ndarray, regularization: float) -> Objective:
    """The paper's term ||tau* - tau||^2 + eps ||tau||^2 (eq. 47-48): (2 (1 + eps), -2 tau*), H as a float."""
    return end_point_weight(regularization), -2.0 * tau_star


def end_point_weight(regularization: float) -> float:
    """h = 2 (1 + eps) [-]: the end-point term's Hessian h I, the term a torque metric weighs (``qp.objective_qp``)."""
    return 2.0 * (1.0 + regularization)


@dataclass(frozen=True)
class TaskStart:
    """What a task may hold the robot to, from a scenario's start: q0 [rad] (nv,) and the end-effector
    frame's rotation R_0 (world <- frame), (3, 3)."""

    q: np.ndarray
    rotation: np.ndarray


def task_start(robot: RobotModel, data: pin.Data, q0: np.ndarray) -> TaskStart:
    """The ``TaskStart`` of a scenario starting at q0 [rad]."""
    q0 = np.array(q0, dtype=float)
    return TaskStart(q0, end_point_rotation(robot, data, q0))


def end_point_rotation(robot: RobotModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Rotation (world <- frame) of the last wire point's frame (the end effector) at q, (3, 3).

    Its own forward-kinematics pass, so that it does not depend on what ``data`` last held.
    """
    pin.forwardKinematics(robot.model, data, q)
    return pin.updateFramePlacement(robot.model, data, robot.point_frames[-1]).rotation.copy()


@dataclass(frozen=True)
class EndPointNullSpace:
    """The end point's null space at one state, for torques.

    Attributes:
        projector: P, the orthogonal projector onto {tau : J M^-1 tau = 0}, the torques that do
            not accelerate the end point, (n, n); symmetric, P^2 = P.
        jacobian: J = J_v, the end point's LOCAL_WORLD_ALIGNED linear rows [m/rad], (3, n).
        acceleration: J M^-1, end-point acceleration per joint torque [m/s^2 per N m], (3, n).
        inertia: Lambda = (J M^-1 J^T)^+, the end point's operational-space inertia [kg], (3, 3).
    """

    projector: np.ndarray
    jacobian: np.ndarray
    acceleration: np.ndarray
    inertia: np.ndarray

    @staticmethod
    def at(state: RobotState) -> EndPointNullSpace:
        """The null space at ``state`` (uses M^-1 and the end point's Jacobian)."""
        jacobian = state.point_jacobians[-1]
        acceleration = jacobian @ state.mass_matrix_inv
        _, singular, vt = np.linalg.svd(acceleration, full_matrices=False)
        kept = vt[singular > SINGULAR_RCOND * singular[0]] if singular[0] > 0 else vt[:0]
        projector = np.eye(len(state.dq)) - kept.T @ kept
        inertia = _psd_pseudo_inverse(acceleration @ jacobian.T, SINGULAR_RCOND**2)
        return EndPointNullSpace(projector, jacobian, acceleration, inertia)

    def consistent(self, tau: np.ndarray) -> np.ndarray:
        """N^T tau = tau - J^T Lambda J M^-1 tau [N m]: tau without the part that accelerates the end point,
        removed through the end point's inertia (dynamically consistent; its joint acceleration is the
        M-orthogonal projection of M^-1 tau onto the end point's null space)."""
        return tau - self.jacobian.T @ (self.inertia @ (self.acceleration @ tau))


def _psd_pseudo_inverse(matrix: np.ndarray, rcond: float) -> np.ndarray:
    """Pseudo-inverse of a symmetric positive semi-definite matrix, eigenvalues below rcond times the largest dropped.

    ``np.linalg.pinv(..., hermitian=True)`` computes the same from the same eigendecomposition at five times the cost
    of this 3 x 3 case (its sorting of singular values).
    """
    values, vectors = np.linalg.eigh(0.5 * (matrix + matrix.T))
    kept = values > rcond * values[-1] if values[-1] > 0 else np.zeros(len(values), dtype=bool)
    return (vectors[:, kept] / values[kept]) @ vectors[:, kept].T


@dataclass
class TaskContext:
    """What the tasks read at one step of one robot.

    Attributes:
        state: the robot state (M, M^-1, the end point's LOCAL_WORLD_ALIGNED Jacobian J_v and J_w).
        rotation: the end-effector frame's rotation (world <- frame) at state.q, (3, 3).
        tau_star: tau*, the impedance controller's torque [N m], (nv,).
        regularization: eps of the end-point task [-].
        start: the scenario's start (q0, R_0).
    """

    state: RobotState
    rotation: np.ndarray
    tau_star: np.ndarray
    regularization: float
    start: TaskStart
    _null_space: EndPointNullSpace | None = field(default=None, repr=False)

    @property
    def end_point_optimum(self) -> np.ndarray:
        """tau_0 = tau*/(1 + eps) [N m]: the minimiser of the end-point task's term alone."""
        return self.tau_star / (1.0 + self.regularization)

    @property
    def null_space(self) -> EndPointNullSpace:
        """The end point's null space at this state (computed once, shared by the tasks)."""
        if self._null_space is None:
            self._null_space = EndPointNullSpace.at(self.state)
        return self._null_space


def null_space_term(context: TaskContext, weight: float, torque: np.ndarray) -> Objective:
    """w ||P (tau - tau_0 - N^T tau_i)||^2 for a task's desired joint torque tau_i = ``torque`` [N m]:
    H = 2 w P, c = -2 w P (tau_0 + N^T tau_i) (P symmetric and idempotent)."""
    space = context.null_space
    target = space.projector @ (context.end_point_optimum + space.consistent(torque))
    return 2.0 * weight * space.projector, -2.0 * weight * target


class Task(Protocol):
    """One term of the QP objective on the torque: ``compute_qp_objective(context) -> (H, c)``."""

    def compute_qp_objective(self, context: TaskContext) -> Objective: ...


class EndPointTask:
    """The paper's end-point impedance task (eq. 42-48): ||tau* - tau||^2 + eps ||tau||^2.

    tau* = clip(J_v^T K_t (p_f - p_x) - B dq + g) comes with the context (the simulation computes it
    for every robot of a batch at once); its keys are ``controller``'s stiffness, damping,
    approach_time and spring_wrench, eps is ``controller.regularization``.
    """

    def __init__(self, regularization: float):
        self.regularization = regularization

    def compute_qp_objective(self, context: TaskContext) -> Objective:
        """H = 2 (1 + eps) I (as the float 2 (1 + eps)), c = -2 tau*."""
        return end_point_objective(context.tau_star, self.regularization)


class PostureTask:
    """A joint-space spring-damper toward q_n, in the end point's null space: a redundant arm keeps its posture.

    tau_p = K_p (q_n - q) - D_p dq [N m], q_n the configured ``nominal`` or the start q0; its term is
    w ||P (tau - tau_0 - N^T tau_p)||^2 (``null_space_term``). Joint differences are q_n - q: the
    simulation's joints are revolute or prismatic (nq = nv), with no angle wrapping.
    """

    def __init__(self, cfg: PostureTaskConfig, nv: int):
        if cfg.nominal is not None and len(cfg.nominal) != nv:
            raise RobotModelError(f"nominal: {len(cfg.nominal)} values given, but the robot has {nv} joints")
        self.cfg = cfg
        self.nominal = None if cfg.nominal is None else np.array(cfg.nominal, dtype=float)

    def torque(self, context: TaskContext) -> np.ndarray:
        """tau_p = K_p (q_n - q) - D_p dq [N m]."""
        nominal = context.start.q if self.nominal is None else self.nominal
        state = context.state
        return self.cfg.stiffness * (nominal - state.q) - self.cfg.damping * state.dq

    def compute_qp_objective(self, context: TaskContext) -> Objective:
        """H = 2 w P, c = -2 w P (tau_0 + N^T tau_p)."""
        return null_space_term(context, self.cfg.weight, self.torque(context))


class OrientationTask:
    """A rotational spring-damper on the end-effector frame, in the end point's null space.

    e = log3(R_d R^T), the rotation vector in world axes that turns the frame's rotation R into the
    desired R_d (the configured rpy, or the start R_0); omega = J_w dq its angular velocity, J_w the
    angular rows 3..5 of the frame's LOCAL_WORLD_ALIGNED Jacobian (world axes, like e); the moment
    m = K_o e - D_o omega [N m] gives tau_o = J_w^T m, and the term is
    w ||P (tau - tau_0 - N^T tau_o)||^2 (``null_space_term``).
    """

    def __init__(self, cfg: OrientationTaskConfig):
        self.cfg = cfg
        self.desired = None if cfg.rpy is None else pin.rpy.rpyToMatrix(np.array(cfg.rpy, dtype=float))

    def error(self, context: TaskContext) -> np.ndarray:
        """e = log3(R_d R^T) [rad], world axes, (3,)."""
        desired = context.start.rotation if self.desired is None else self.desired
        return pin.log3(desired @ context.rotation.T)

    def torque(self, context: TaskContext) -> np.ndarray:
        """tau_o = J_w^T (K_o e - D_o J_w dq) [N m]."""
        angular = context.state.ee_angular_jacobian
        moment = self.cfg.stiffness * self.error(context) - self.cfg.damping * (angular @ context.state.dq)
        return angular.T @ moment

    def compute_qp_objective(self, context: TaskContext) -> Objective:
        """H = 2 w P, c = -2 w P (tau_0 + N^T tau_o)."""
        return null_space_term(context, self.cfg.weight, self.torque(context))


#: ``type`` of a ``controller.tasks`` entry -> factory(options, robot).
TASK_TYPES = {
    "posture": lambda options, robot: PostureTask(options, robot.nv),
    "orientation": lambda options, robot: OrientationTask(options),
}


def build_tasks(config: Config, robot: RobotModel) -> tuple[Task, ...]:
    """The controller's tasks: the paper's end-point task, then ``controller.tasks`` in order.

    Raises:
        RobotModelError: an entry does not fit the robot (the message names the entry's key).
    """
    tasks: list[Task] = [EndPointTask(config.controller.regularization)]
    for i, entry in enumerate(config.controller.tasks):
        try:
            tasks.append(TASK_TYPES[entry.type](entry, robot))
        except RobotModelError as exc:
            raise RobotModelError(f"controller.tasks.{i}.{exc}") from None
    return tuple(tasks)
