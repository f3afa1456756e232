"""safety/joint_velocity.py: |dq_k+1| <= dq_max at the end of every step, as rows on the torque."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.config import (
    Config,
    ConfigError,
    ImpactEnergyConfig,
    JointVelocityConfig,
    SolverConfig,
    config_from_text,
    with_overrides,
)
from safeqp_cli.qp import solve, torque_qp
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import JointVelocity
from safeqp_cli.scenario import Scenario
from safeqp_cli.simulation import simulate

DT = 0.002  # [s], Config()'s
EPS = 0.01
#: dq_k+1 from the rows against the explicit step computed here: the same products in another
#: order, on speeds of a few rad/s [rad/s].
STEP_TOL = 1e-9
#: A QP solution meets its rows to the solvers' feasibility tolerance, 1e-8 on unit-norm rows whose
#: norm dt |M^-1| is ~1e-3..1 [rad/s].
QP_TOL = 1e-7


def _next_velocity(state, context, tau):
    return state.dq + DT * state.mass_matrix_inv @ (tau + context.tau_external - state.gamma)


def test_rows_are_the_explicit_steps_velocity_bounds(robot, data, rng, safety_context):
    """A tau - b is (dq_k+1 - dq_max, -dq_k+1 - dq_max) for any torque: the rows hold exactly when every
    joint ends the step within +-dq_max."""
    constraint = JointVelocity(JointVelocityConfig(limit=2.5))
    for _ in range(10):
        state = compute_state(robot, data, rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.5, 6))
        context = safety_context(state, np.array([0.6, -0.4, 0.9]))
        rows, values = constraint.compute(context)
        assert rows.count == 2 * robot.nv and rows.variable == "torque"
        assert values["joint_speed_margin"] == pytest.approx(2.5 - np.abs(state.dq).max(), rel=0, abs=1e-15)
        tau = rng.uniform(-320.0, 320.0, robot.nv)
        dq_next = _next_velocity(state, context, tau)
        np.testing.assert_allclose(rows.A @ tau - rows.b, np.concatenate([dq_next - 2.5, -dq_next - 2.5]),
                                   rtol=0, atol=STEP_TOL)


def test_a_qp_torque_driving_every_joint_fast_is_held_to_the_limit(robot, data, rng, safety_context):
    """The QP with the rows, asked for a torque that would spin every joint beyond dq_max within the step,
    returns one whose step ends within the limit, and some joint at it (the rows bind)."""
    constraint = JointVelocity(JointVelocityConfig(limit=1.0))
    for _ in range(5):
        state = compute_state(robot, data, rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 0.3, 6))
        context = safety_context(state, np.array([0.6, -0.4, 0.9]))
        rows, _ = constraint.compute(context)
        tau_star = state.gravity + 1e4 * np.sign(rng.normal(size=robot.nv))
        assert np.abs(_next_velocity(state, context, tau_star / (1 + EPS))).max() > 1.0
        tau, status = solve(torque_qp(tau_star, EPS, rows), SolverConfig(name="clarabel"))
        assert status.usable
        dq_next = _next_velocity(state, context, tau)
        assert np.abs(dq_next).max() <= 1.0 + QP_TOL
        assert np.abs(dq_next).max() == pytest.approx(1.0, abs=1e-6)


def test_a_simulation_with_the_limit_keeps_every_joint_within_it(robot):
    """With the torque limits inside the QP, every sample after a step whose rows held (qp_slack = 0) has
    |dq| <= dq_max; without the rows the same scenario's joints are faster. The margin is recorded."""
    scenario = Scenario(np.array([0.0, -0.6, 1.2, 0.3, -0.5, 0.2]), np.array([0.45, 0.35, 0.55]),
                        np.array([[0.4, 0.2, 0.5]]))
    base = with_overrides(Config(), "simulation", duration=1.0)
    free = simulate(base, scenario, True, robot)
    fastest = float(np.nanmax(np.abs(free.arrays["dq"])))
    limit = 0.5 * fastest
    limited = with_overrides(base, "constraints", torque_limit="qp",
                             safety=(ImpactEnergyConfig(), JointVelocityConfig(limit=limit)))
    trace = simulate(limited, scenario, True, robot)
    a = trace.arrays
    held = a["qp_slack"][:-1] == 0
    assert held.all()
    assert np.abs(a["dq"][1:][held]).max() <= limit + QP_TOL
    np.testing.assert_allclose(a["joint_speed_margin"], limit - np.abs(a["dq"]).max(axis=1), rtol=0, atol=1e-12)


def test_config_refuses_a_limit_that_is_not_positive():
    with pytest.raises(ConfigError, match="limit"):
        config_from_text("constraints:\n  safety:\n    - {type: joint_velocity, limit: 0.0}\n")
    with pytest.raises(ConfigError, match="speed"):
        config_from_text("constraints:\n  safety:\n    - {type: joint_velocity, speed: 3.0}\n")
    assert config_from_text("constraints:\n  safety:\n    - {type: joint_velocity, limit: 3.0}\n"
                            ).constraints.safety[0] == JointVelocityConfig(limit=3.0)
    assert Config().constraints.safety[0].type == "impact_energy"
