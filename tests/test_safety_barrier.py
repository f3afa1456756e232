"""safety/barrier.py: the speed barrier h_k+1 >= (1 - alpha) max(h_k, 0) on every link's approach speed margin."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from safeqp_cli.config import ImpactEnergyConfig, LimitsConfig, SolverConfig, SpeedBarrierConfig
from safeqp_cli.geometry import closest_points, point_jacobian, points_at
from safeqp_cli.qp import solve, torque_qp
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import ImpactEnergy, SpeedBarrier, energy_limit

DT = 0.002  # [s]
EPS = 0.01
LIMITS = LimitsConfig()
#: Barrier condition at the QP's solution: the rows are the condition rewritten, so only the
#: solvers' feasibility tolerance remains (1e-8 on unit-norm rows, |A| ~ dt |J M^-1| ~ 1e-3) [m/s].
CONDITION_TOL = 1e-8


def _margins(robot, state, obstacle, limits=LIMITS, margin=0.0):
    """h of every link's nearest point at ``state`` (on its capsule: d the surface distance), and its
    (J_p, v_lim) [m/s]."""
    s, d = closest_points(state.points, obstacle, state.radii)
    out = []
    for link in range(robot.n_links):
        gap = obstacle - points_at(state.points, s)[link]
        u = gap / np.linalg.norm(gap)
        j = u @ point_jacobian(state.point_jacobians, link, s[link])
        limit = math.sqrt(2.0 * (1 - margin) * energy_limit(d[link], limits) * (j @ state.mass_matrix_inv @ j))
        out.append((limit - max(j @ state.dq, 0.0), j, limit))
    return out


@pytest.mark.parametrize("decay", [0.2, 1.0])
def test_barrier_condition_holds_step_to_step_on_a_frozen_state(robot, data, rng, safety_context, decay):
    """From frozen random states moving toward an obstacle: the QP with the barrier rows and a torque
    target pushing every link toward it returns a torque whose step gives, at every link's nearest point
    of the predicted pose, h_k+1 >= (1 - alpha) max(h_k, 0) (h_k+1 with v_k+1 = J' dq_k+1 linear in tau)."""
    barrier = SpeedBarrier(SpeedBarrierConfig(decay=decay), LIMITS)
    checked = 0
    while checked < 8:
        q, dq = rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.5, 6)
        state = compute_state(robot, data, q, dq)
        link = int(rng.integers(1, robot.n_links))
        base = points_at(state.points[link : link + 2], np.array([0.5]))[0]
        obstacle = base + 0.2 * state.point_velocities[link + 1] / max(
            np.linalg.norm(state.point_velocities[link + 1]), 1e-9)
        context = safety_context(state, obstacle)
        rows, values = barrier.compute(context)
        if rows.count != robot.n_links:
            continue
        before = _margins(robot, state, obstacle)
        np.testing.assert_allclose(values["barrier_margin"], [min(h for h, _, _ in before)], rtol=1e-12)
        tau_star = 1e3 * rows.A.sum(axis=0)
        tau, status = solve(torque_qp(tau_star, EPS, rows), SolverConfig(name="daqp"))
        assert status.usable
        dq_next = state.dq + DT * state.mass_matrix_inv @ (tau + context.tau_external - state.gamma)
        then = context.predicted().state
        for (h_k, _, _), (_, j1, limit1) in zip(before, _margins(robot, then, obstacle)):
            h_next = limit1 - j1 @ dq_next
            assert h_next >= (1.0 - decay) * max(h_k, 0.0) - CONDITION_TOL
        checked += 1


def test_alpha_one_is_the_predicted_per_link_impact_row(robot, data, rng, safety_context):
    """alpha = 1 keeps only h_k+1 >= 0: the rows of impact_energy with per_link and predict."""
    barrier = SpeedBarrier(SpeedBarrierConfig(decay=1.0, margin=0.05), LIMITS)
    impact = ImpactEnergy(ImpactEnergyConfig(per_link=True, predict=True, margin=0.05), LIMITS)
    for _ in range(5):
        state = compute_state(robot, data, rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.0, 6))
        context = safety_context(state, np.array([0.6, -0.4, 0.9]))
        a, _ = barrier.compute(context)
        b, _ = impact.compute(context)
        np.testing.assert_allclose(a.A, b.A, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(a.b, b.b, rtol=1e-12, atol=1e-12)


def test_braking_cap(robot):
    """braking_deceleration a_b caps v_lim(d) at sqrt(v_c^2 + 2 a_b (d - d_safe)), v_c the speed limit at
    E_safe; up to d_safe and for a_b = 0 the cap is not there."""
    inv_mass = 0.2  # [1/kg]
    free = SpeedBarrier(SpeedBarrierConfig(), LIMITS)
    capped = SpeedBarrier(SpeedBarrierConfig(braking_deceleration=1.0), LIMITS)
    v_c = math.sqrt(2.0 * LIMITS.energy_safe * inv_mass)
    for d in (0.05, 0.1):
        assert capped.speed_limit(d, inv_mass) == pytest.approx(v_c, rel=1e-15) == free.speed_limit(d, inv_mass)
    for d in (0.3, 1.0, 3.0):
        expected = min(free.speed_limit(d, inv_mass), math.sqrt(v_c**2 + 2.0 * 1.0 * (d - 0.1)))
        assert capped.speed_limit(d, inv_mass) == pytest.approx(expected, rel=1e-14)
    assert capped.speed_limit(3.0, inv_mass) < free.speed_limit(3.0, inv_mass)


def test_capsule_margins_use_the_surface_distance(capsule_robot, capsule_state, rng, safety_context):
    """On capsule links h = v_lim(d) - max(v, 0) with d = |o - p| - r, the surface distance, and J_p = u^T J_v
    of the axis point: the barrier's smallest margin is the recomputed one, and its rows' bounds differ from
    those of the same state taken as the wire (the radius dropped, at both poses)."""
    barrier = SpeedBarrier(SpeedBarrierConfig(), LIMITS)
    for _ in range(6):
        state = capsule_state(speed=1.5)
        obstacle = state.points[2] + rng.uniform(0.3, 0.8) * rng.normal(size=3) / math.sqrt(3)
        rows, values = barrier.compute(safety_context(state, obstacle, model=capsule_robot))
        margins = [h for h, _, _ in _margins(capsule_robot, state, obstacle)]
        np.testing.assert_allclose(values["barrier_margin"], [min(margins)], rtol=1e-12)
        wire, _ = barrier.compute(safety_context(dataclasses.replace(state, radii=None, angular_jacobians=None),
                                                 obstacle))
        assert rows.count == wire.count and not np.allclose(rows.b, wire.b, rtol=1e-6, atol=0)
