"""controller.py: spring end, impedance torque with gravity compensation, torque clipping (eq. 42-46)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from safeqp_cli.config import ControllerConfig
from safeqp_cli.controller import ImpedanceTask, fallback_torque, impedance_torque, task_torque, transpose_times
from safeqp_cli.robot import compute_state

CTRL = ControllerConfig()
PAPER_CODE = ControllerConfig(spring_wrench="paper_code")
TAU_MAX = 320.0  # [N m]
K_T = 175.0  # [N/m]
B = 7.5  # [N m s/rad]
T_STAR = 2.5  # [s]
TORQUE_TOL = 1e-9  # torques ~1e2 N m from the same Pinocchio quantities by a different route: rounding only


def _jacobian_lwa(robot, q):
    """LOCAL_WORLD_ALIGNED 6xN Jacobian of the end-effector frame, computed here with Pinocchio directly."""
    data = robot.create_data()
    return pin.computeFrameJacobian(robot.model, data, q, robot.point_frames[-1], pin.LOCAL_WORLD_ALIGNED)


def test_spring_end_is_linear_then_constant():
    """p_f(t) = p_0 + t/T* (goal - p_0) for t < T* and exactly the goal from T* on (eq. 46); the values are
    chosen so that p_0 + (goal - p_0) != goal in floating point, so t = T* must take the constant branch."""
    start, goal = np.array([0.1, 0.2, 0.3]), np.array([0.7, -0.35, 1.1])
    assert np.any(start + (goal - start) != goal)
    task = ImpedanceTask(start, goal)
    np.testing.assert_array_equal(task.spring_end(0.0, T_STAR), start)
    for t in (0.5, 1.25, 2.0, 2.499):
        np.testing.assert_allclose(task.spring_end(t, T_STAR), start + t / T_STAR * (goal - start), rtol=0, atol=1e-15)
    for t in (T_STAR, 2.502, 4.0, 100.0):
        np.testing.assert_array_equal(task.spring_end(t, T_STAR), goal)
    # The line is travelled at constant speed |goal - start| / T*.
    steps = np.array([task.spring_end(t, T_STAR) for t in np.arange(0.0, 2.5, 0.1)])
    np.testing.assert_allclose(np.diff(steps, axis=0), np.tile(0.1 / T_STAR * (goal - start), (24, 1)),
                               rtol=0, atol=1e-14)


def test_task_torque_at_rest(robot, data, rng, random_state):
    """At dq = 0: tau_t = J_v^T K_t (p_f - p_x) + g(q), with J_v and g computed here with Pinocchio directly."""
    for _ in range(10):
        q, _ = random_state()
        state = compute_state(robot, data, q, np.zeros(6))
        goal = rng.uniform(-2.0, 2.0, 3)
        task = ImpedanceTask(state.points[-1] + rng.normal(0.0, 0.3, 3), goal)
        t = float(rng.uniform(0.0, 4.0))
        tau_t, _ = task_torque(state, task, t, CTRL, TAU_MAX)
        p_x = robot.model.createData()
        pin.framesForwardKinematics(robot.model, p_x, q)
        p_x = p_x.oMf[robot.point_frames[-1]].translation
        force = K_T * (task.spring_end(t, T_STAR) - p_x)
        g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
        expected = _jacobian_lwa(robot, q)[:3].T @ force + g
        np.testing.assert_allclose(tau_t, expected, rtol=0, atol=TORQUE_TOL)


def test_correct_spring_is_the_consistent_world_pairing(robot, data, rng, random_state):
    """The default tau_S is the force F at p_x paired consistently: the wrench about the world origin
    (F, p_x x F) with Pinocchio's WORLD Jacobian (velocity of the point at the origin, omega) gives J_v^T F."""
    for _ in range(5):
        q, _ = random_state()
        state = compute_state(robot, data, q, np.zeros(6))
        task = ImpedanceTask(state.points[-1], rng.uniform(-2.0, 2.0, 3))
        tau_t, _ = task_torque(state, task, 3.0, CTRL, TAU_MAX)
        force = K_T * (task.goal - state.points[-1])
        world = pin.computeFrameJacobian(robot.model, robot.model.createData(), q, robot.point_frames[-1], pin.WORLD)
        wrench = np.concatenate([force, np.cross(state.points[-1], force)])  # Pinocchio order: [linear; angular]
        np.testing.assert_allclose(tau_t - state.gravity, world.T @ wrench, rtol=0, atol=TORQUE_TOL)


def test_joint_damping(robot, data, random_state):
    """tau_t(dq) - tau_t(0) = -B dq with B = 7.5 I (eq. 42, 45): the spring and g do not depend on dq."""
    q, dq = random_state(speed=2.0)
    task = ImpedanceTask(np.zeros(3), np.array([1.0, 1.0, 1.0]))
    moving, _ = task_torque(compute_state(robot, data, q, dq), task, 1.0, CTRL, TAU_MAX)
    resting, _ = task_torque(compute_state(robot, data, q, np.zeros(6)), task, 1.0, CTRL, TAU_MAX)
    np.testing.assert_allclose(moving - resting, -B * dq, rtol=0, atol=TORQUE_TOL)


def test_paper_code_option_adds_the_moment_term(robot, data, rng, random_state):
    """'paper_code' differs from the default by exactly J_w^T (p_x x F), J_w the angular rows of the
    end-effector's Jacobian (the paper's MATLAB pairing of the origin wrench with the point Jacobian)."""
    for _ in range(5):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        task = ImpedanceTask(state.points[-1], rng.uniform(-2.0, 2.0, 3))
        default, _ = task_torque(state, task, 1.0, CTRL, TAU_MAX)
        paper, _ = task_torque(state, task, 1.0, PAPER_CODE, TAU_MAX)
        force = K_T * (task.spring_end(1.0, T_STAR) - state.points[-1])
        j_w = _jacobian_lwa(robot, q)[3:]
        extra = j_w.T @ np.cross(state.points[-1], force)
        assert np.abs(extra).max() > 1.0  # the two options are really different here
        np.testing.assert_allclose(paper - default, extra, rtol=0, atol=TORQUE_TOL)


def test_desired_torque_is_clipped_at_320(robot, data):
    """tau* = clip(tau_t, -320, 320) elementwise (eq. 43). Straight up (q = 0, g = 0) with the spring 1 m
    along +y: F = 175 N on p_x = (0, 0, 3.1) gives tau_t = -175 (2.5, 1.5, 0.5) on joints 2, 4, 6 by hand;
    joint 2 saturates at exactly -320 N m, the others stay tau_t; along -y the signs flip."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    for sign in (1.0, -1.0):
        task = ImpedanceTask(state.points[-1], state.points[-1] + np.array([0.0, sign, 0.0]))
        tau_t, tau_star = task_torque(state, task, T_STAR, CTRL, TAU_MAX)
        expected = -sign * K_T * np.array([0.0, 2.5, 0.0, 1.5, 0.0, 0.5])
        np.testing.assert_allclose(tau_t, expected, rtol=0, atol=TORQUE_TOL)
        np.testing.assert_array_equal(tau_star, np.clip(tau_t, -TAU_MAX, TAU_MAX))
        assert tau_star[1] == -sign * TAU_MAX
        np.testing.assert_array_equal(tau_star[[0, 2, 3, 4, 5]], tau_t[[0, 2, 3, 4, 5]])


def test_fallback_torque(robot, data, random_state):
    """The QP-failure fallback is gravity compensation plus joint damping, clipped to the limit."""
    q, dq = random_state(speed=3.0)
    state = compute_state(robot, data, q, dq)
    np.testing.assert_array_equal(fallback_torque(state, CTRL, TAU_MAX),
                                  np.clip(state.gravity - B * dq, -TAU_MAX, TAU_MAX))
    np.testing.assert_array_equal(fallback_torque(state, CTRL, 1.0), np.clip(state.gravity - B * dq, -1.0, 1.0))


def test_controller_defaults_are_the_papers():
    """K_t = 175, B = 7.5, T* = 2.5 s, eps = 0.01 and the correct spring pairing by default."""
    assert (CTRL.stiffness, CTRL.damping, CTRL.approach_time, CTRL.regularization) == (K_T, B, T_STAR, 0.01)
    assert CTRL.spring_wrench == "point"
    with pytest.raises(ValueError):
        ControllerConfig(spring_wrench="world")


def test_transpose_times_is_the_matrix_product_and_batch_invariant(rng):
    """J^T v by fixed-order elementwise sums: equal to the matrix product up to rounding, and each row of
    a stacked batch has exactly the bits of the same robot computed alone."""
    jacobians, forces = rng.normal(size=(7, 3, 6)), rng.normal(size=(7, 3))
    batch = transpose_times(jacobians, forces)
    for j, f, row in zip(jacobians, forces, batch):
        np.testing.assert_allclose(row, j.T @ f, rtol=0, atol=1e-14)  # six sums of three O(1) products
        np.testing.assert_array_equal(transpose_times(j, f), row)


@pytest.mark.parametrize("ctrl", [CTRL, PAPER_CODE], ids=["point", "paper_code"])
def test_impedance_torque_batch_rows_equal_single_robots(robot, data, rng, random_state, ctrl):
    """impedance_torque on B stacked robots gives each the torques it gets alone, bit for bit."""
    states = [compute_state(robot, data, *random_state(speed=1.0)) for _ in range(5)]
    goals = rng.uniform(-2.0, 2.0, (5, 3))
    starts = np.array([s.points[-1] for s in states])
    jac = np.array([np.concatenate([s.point_jacobians[-1], s.ee_angular_jacobian]) for s in states])
    dq, g = np.array([s.dq for s in states]), np.array([s.gravity for s in states])
    task = ImpedanceTask(starts + 0.1, goals)
    tau_t, tau_star = impedance_torque(starts, jac, dq, g, task, 1.0, ctrl, TAU_MAX)
    for i, state in enumerate(states):
        single = task_torque(state, ImpedanceTask(starts[i] + 0.1, goals[i]), 1.0, ctrl, TAU_MAX)
        np.testing.assert_array_equal(single[0], tau_t[i])
        np.testing.assert_array_equal(single[1], tau_star[i])
