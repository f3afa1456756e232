"""safety/impact.py: effective mass, impact energy, energy limit and the impact row (docs/method.md, Rows and the
QP)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from safeqp_cli.config import ImpactEnergyConfig, LimitsConfig, SolverConfig
from safeqp_cli.geometry import approach_candidates, approaching_point, closest_points, point_jacobian, points_at
from safeqp_cli.qp import QPStatus, acceleration_qp, solve, torque_qp
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import energy_limit, impact_energy_rows
from safeqp_cli.safety.impact import GUARD_RANK_TOL, ImpactEnergy, guard_rows, impact_rows_at, measure_approach

DT = 0.002  # the paper's time step [s]
EPS = 0.01  # the paper's QP regularization
LIMITS = LimitsConfig()
HAND_TOL = 1e-12  # hand values at q = 0 are products of a few exact decimals and one 6x6 inverse: rounding only
# row slack in m/s: solvers meet unit-norm rows to ~1e-8 N m, times |A| = dt |J_ap M^-1| ~ 1e-3 (measured 2e-12)
ROW_TOL = 1e-9
VEL_TOL = 1e-9  # J_ap dq_{k+1} vs its bound [m/s]: the row is the bound rewritten, so only the row's slack remains
# Accuracy of a QP minimiser [N m]: DAQP (active set) is exact up to rounding; Clarabel stops at a relative
# duality gap of 1e-8, which can leave the minimiser ~1e-3 N m off (see test_qp.py). Feasibility stays tight.
SOLUTION_TOL = {"daqp": 1e-6, "clarabel": 5e-3}
SOLVERS = ("clarabel", "daqp")


@pytest.fixture
def hand_case(robot, data):
    """q = 0 (straight up), only joint 2 turning at 2 rad/s about +x, obstacle 0.3 m on the -y side of
    the middle of link 3. Points above joint 2 (z = 0.6 m) move with velocity (0, -w (z - 0.6), 0),
    so the approaching point is (0, 0, 1.35): link 3, s = 0.5, d = 0.3 m, u = (0, -1, 0),
    J_ap = u^T J_v = (0, 0.75, 0, 0, 0, 0) and v_ap = 0.75 w."""
    w = 2.0
    state = compute_state(robot, data, np.zeros(6), np.array([0.0, w, 0.0, 0.0, 0.0, 0.0]))
    obstacle = np.array([0.0, -0.3, 1.35])
    return state, obstacle, w


def test_energy_limit_eq14():
    """E_lim(d) = E_safe = 3 J for d <= d_safe = 0.1 m and 3 + 17.5 (d - 0.1) beyond (eq. 14);
    kappa_E = (10 - 3)/(0.5 - 0.1), so E_lim(0.5 m) = 10 J."""
    assert energy_limit(0.05, LIMITS) == 3.0
    assert energy_limit(0.0, LIMITS) == 3.0
    assert energy_limit(0.1, LIMITS) == 3.0
    assert energy_limit(0.3, LIMITS) == pytest.approx(3.0 + 17.5 * 0.2, abs=HAND_TOL)
    assert energy_limit(0.5, LIMITS) == pytest.approx(10.0, abs=HAND_TOL)
    np.testing.assert_allclose(energy_limit(np.array([0.05, 0.1, 0.3]), LIMITS), [3.0, 3.0, 6.5], rtol=0, atol=HAND_TOL)
    custom = LimitsConfig(energy_safe=1.0, distance_safe=0.2, energy_slope=2.0)
    assert energy_limit(0.7, custom) == pytest.approx(2.0, abs=HAND_TOL)


def test_effective_mass_and_energy_by_hand(hand_case):
    """On the hand configuration the diagnostics give link 3, s = 0.5, d = 0.3 m, J_ap = (0, 0.75, 0, ...),
    v_ap = 0.75 w, m_ap = 1/(J_ap M^-1 J_ap^T) with M^-1 inverted here from Pinocchio's M,
    E_imp = 1/2 m_ap v_ap^2 and E_lim(0.3 m) = 6.5 J."""
    state, obstacle, w = hand_case
    _, diag = impact_energy_rows(state, obstacle[None], np.zeros(6), DT, LIMITS)
    j_ap = np.array([0.0, 0.75, 0.0, 0.0, 0.0, 0.0])
    minv = np.linalg.inv(state.mass_matrix)
    mass = 1.0 / (0.75**2 * minv[1, 1])
    velocity = 0.75 * w

    assert diag.link[0] == 3
    assert diag.s[0] == pytest.approx(0.5, abs=HAND_TOL)
    assert diag.distance[0] == pytest.approx(0.3, abs=HAND_TOL)
    np.testing.assert_allclose(diag.row_jacobian[0], j_ap, rtol=0, atol=HAND_TOL)
    assert diag.jacobian_norm[0] == pytest.approx(0.75, abs=HAND_TOL)
    assert diag.velocity[0] == pytest.approx(velocity, abs=HAND_TOL)
    assert diag.mass[0] == pytest.approx(mass, rel=1e-12)
    assert diag.energy[0] == pytest.approx(0.5 * mass * velocity**2, rel=1e-12)
    assert diag.limit[0] == pytest.approx(6.5, abs=HAND_TOL)


def test_torque_row_by_hand(hand_case):
    """Torque-form row (24) on the hand configuration: A = dt J_ap M^-1 and
    b = sqrt(2 E_lim / m_ap) - J_ap (dq + dt M^-1 (tau_e - gamma)) with the '+' of (24), not the '-' of VI-C;
    the acceleration form (23): A = dt J_ap, b = sqrt(2 E_lim / m_ap) - J_ap dq."""
    state, obstacle, w = hand_case
    tau_e = np.array([1.0, -2.0, 3.0, 0.5, 0.0, -1.0])
    j_ap = np.array([0.0, 0.75, 0.0, 0.0, 0.0, 0.0])
    minv = np.linalg.inv(state.mass_matrix)
    mass = 1.0 / (j_ap @ minv @ j_ap)
    speed_limit = np.sqrt(2 * 6.5 / mass)

    rows, _ = impact_energy_rows(state, obstacle[None], tau_e, DT, LIMITS, "torque")
    assert rows.count == 1 and rows.variable == "torque"
    np.testing.assert_allclose(rows.A[0], DT * j_ap @ minv, rtol=1e-12, atol=1e-15)
    expected_b = speed_limit - j_ap @ (state.dq + DT * minv @ (tau_e - state.gamma))
    assert rows.b[0] == pytest.approx(expected_b, rel=1e-12)
    typo_b = speed_limit - j_ap @ (state.dq - DT * minv @ (tau_e - state.gamma))
    assert abs(rows.b[0] - typo_b) > 1e-4  # the two signs are distinguishable here

    rows, _ = impact_energy_rows(state, obstacle[None], tau_e, DT, LIMITS, "acceleration")
    assert rows.variable == "acceleration"
    np.testing.assert_allclose(rows.A[0], DT * j_ap, rtol=0, atol=HAND_TOL)
    assert rows.b[0] == pytest.approx(speed_limit - 0.75 * w, rel=1e-12)


def test_one_row_per_obstacle_with_an_approaching_point(hand_case):
    """Obstacles without an approaching point (here on the +y side, where everything moves away) add no row
    and have NaN diagnostics; the others add one row each, in obstacle order."""
    state, obstacle, _ = hand_case
    away = np.array([0.0, 0.3, 1.35])
    obstacles = np.array([away, obstacle, obstacle + [0.0, -0.2, 0.0]])
    rows, diag = impact_energy_rows(state, obstacles, np.zeros(6), DT, LIMITS)
    assert rows.count == 2
    for name in ("energy", "limit", "distance", "velocity", "mass", "jacobian_norm", "link", "s"):
        values = getattr(diag, name)
        assert np.isnan(values[0]) and np.all(np.isfinite(values[1:])), name
    assert np.all(np.isnan(diag.row_jacobian[0]))
    np.testing.assert_allclose(diag.distance[1:], [0.3, 0.5], rtol=0, atol=HAND_TOL)
    single, _ = impact_energy_rows(state, obstacles[1:2], np.zeros(6), DT, LIMITS)
    np.testing.assert_array_equal(rows.A[0], single.A[0])
    np.testing.assert_array_equal(rows.b[0], single.b[0])


def test_no_rows_at_rest(robot, data, random_state):
    """With dq = 0 nothing approaches: no row, every diagnostic NaN."""
    q, _ = random_state()
    state = compute_state(robot, data, q, np.zeros(6))
    rows, diag = impact_energy_rows(state, np.array([[1.0, 0.5, 1.0]]), np.zeros(6), DT, LIMITS)
    assert rows.count == 0 and rows.A.shape == (0, 6)
    assert np.isnan(diag.energy[0]) and np.isnan(diag.mass[0])


def _frozen_cases(robot, data, rng, count, near_bound=None):
    """Random states with an obstacle near a link that has an approaching point, and a random tau_e.

    With ``near_bound`` = c, dq is rescaled so that v_ap = c sqrt(2 E_lim / m_ap): a positive scale keeps
    the approaching point (the rate f(s) scales with dq), so one step of a moderate torque can reach the bound.
    """
    cases = []
    while len(cases) < count:
        q, dq = rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.0, 6)
        state = compute_state(robot, data, q, dq)
        link = rng.integers(1, robot.n_links)
        base = points_at(state.points[link : link + 2], np.array([rng.uniform()]))[0]
        direction = rng.normal(size=3)
        obstacle = base + rng.uniform(0.05, 0.5) * direction / np.linalg.norm(direction)
        tau_e = rng.normal(0.0, 5.0, 6)
        rows, diag = impact_energy_rows(state, obstacle[None], tau_e, DT, LIMITS, "torque")
        if not rows.count:
            continue
        if near_bound is not None:
            if not diag.velocity[0] > 1e-3:
                continue
            bound = np.sqrt(2.0 * diag.limit[0] / diag.mass[0])
            state = compute_state(robot, data, q, dq * (near_bound * bound / diag.velocity[0]))
            before = diag
            rows, diag = impact_energy_rows(state, obstacle[None], tau_e, DT, LIMITS, "torque")
            assert diag.link[0] == before.link[0] and diag.s[0] == pytest.approx(before.s[0], abs=1e-9)
        cases.append((state, obstacle, tau_e, rows, diag))
    return cases


@pytest.mark.parametrize("solver", SOLVERS)
def test_impact_row_bounds_the_next_velocity(robot, data, rng, solver):
    """From frozen random states with an approaching point: a QP with a large tau* pushing toward the
    obstacle gives a torque on the row (active) within the torque limit; applied for one step with the
    paper's integration it gives J_ap dq_{k+1} <= sqrt(2 E_lim / m_ap) (J_ap of step k) to tight tolerance.
    The acceleration-form row, solved as its own QP, gives the same torque and the same bound."""
    cfg = SolverConfig(name=solver)
    checked = 0
    for state, obstacle, tau_e, rows, diag in _frozen_cases(robot, data, rng, 12, near_bound=0.95):
        j_ap = diag.row_jacobian[0]
        bound = np.sqrt(2.0 * diag.limit[0] / diag.mass[0])
        a, b = rows.A[0], rows.b[0]
        # x0 = gamma - tau_e keeps v_ap (slack b - a x0 > 0); the target overshoots the row by that slack.
        x0 = state.gamma - tau_e
        tau_star = (1.0 + EPS) * (x0 + 2.0 * (b - a @ x0) * a / (a @ a))
        tau, status = solve(torque_qp(tau_star, EPS, rows), cfg)
        assert status is QPStatus.SOLVED
        if np.any(np.abs(tau) > robot.torque_limit):
            continue  # clipped case: the row promises nothing about the clipped torque
        checked += 1
        assert rows.A @ tau <= rows.b + ROW_TOL
        optimality = np.linalg.norm(a) * SOLUTION_TOL[solver]  # slack error of an inexact minimiser
        assert abs(rows.A[0] @ tau - rows.b[0]) <= ROW_TOL + optimality  # active: the check is at the bound
        ddq = state.mass_matrix_inv @ (tau + tau_e - state.gamma)
        dq_next = state.dq + DT * ddq
        assert j_ap @ dq_next <= bound + VEL_TOL
        assert j_ap @ dq_next >= bound - VEL_TOL - optimality

        acc_rows, _ = impact_energy_rows(state, obstacle[None], tau_e, DT, LIMITS, "acceleration")
        offset = state.gamma - tau_e
        ddq_acc, status = solve(acceleration_qp(tau_star, EPS, state.mass_matrix, offset, acc_rows), cfg)
        assert status is QPStatus.SOLVED
        assert acc_rows.A @ ddq_acc <= acc_rows.b + ROW_TOL
        assert j_ap @ (state.dq + DT * ddq_acc) <= bound + VEL_TOL
        np.testing.assert_allclose(state.mass_matrix @ ddq_acc + offset, tau, rtol=0, atol=SOLUTION_TOL[solver])
    assert checked >= 6


def test_acceleration_row_is_the_torque_row_mapped(robot, data, rng):
    """For any torque, the acceleration row (23) evaluated at ddq = M^-1 (tau + tau_e - gamma) has the same
    slack as the torque row (24) at tau: A_tau = A_acc M^-1 and b_tau = b_acc + A_acc M^-1 (gamma - tau_e)."""
    for state, obstacle, tau_e, rows, _ in _frozen_cases(robot, data, rng, 10):
        acc, _ = impact_energy_rows(state, obstacle[None], tau_e, DT, LIMITS, "acceleration")
        minv = state.mass_matrix_inv
        np.testing.assert_allclose(rows.A, acc.A @ minv, rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(rows.b, acc.b + acc.A @ minv @ (state.gamma - tau_e), rtol=1e-10, atol=1e-12)
        tau = rng.normal(0.0, 100.0, 6)
        ddq = minv @ (tau + tau_e - state.gamma)
        np.testing.assert_allclose(acc.A @ ddq - acc.b, rows.A @ tau - rows.b, rtol=0, atol=1e-10)


def test_impact_rows_at_given_approaches_is_impact_energy_rows(hand_case):
    """impact_rows_at on each obstacle's approaching_point gives impact_energy_rows' rows and diagnostics
    bitwise, in both forms; obstacles without an approaching point give NaNs."""
    state, obstacle, _ = hand_case
    obstacles = np.array([[0.0, 0.3, 1.35], obstacle, obstacle + [0.0, -0.2, 0.1]])
    approaches = [approaching_point(state.points, state.point_velocities, o) for o in obstacles]
    assert approaches[0] is None and None not in approaches[1:]
    tau_e = np.array([1.0, -2.0, 3.0, 0.5, 0.0, -1.0])
    for formulation in ("torque", "acceleration"):
        rows, diag = impact_rows_at(state, approaches, tau_e, DT, LIMITS, formulation)
        expected_rows, expected = impact_energy_rows(state, obstacles, tau_e, DT, LIMITS, formulation)
        assert rows.variable == expected_rows.variable == formulation
        assert rows.A.tobytes() == expected_rows.A.tobytes() and rows.b.tobytes() == expected_rows.b.tobytes()
        for name in ("energy", "limit", "distance", "velocity", "mass", "jacobian_norm", "link", "s", "row_jacobian"):
            a, b = getattr(diag, name), getattr(expected, name)
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), name
            assert np.array_equal(a[:1], np.full_like(a[:1], np.nan), equal_nan=True), name
    rows, diag = impact_rows_at(state, [], tau_e, DT, LIMITS)
    assert rows.count == 0 and diag.energy.shape == (0,) and diag.row_jacobian.shape == (0, 6)


def test_measurement_is_the_rows_diagnostics(hand_case):
    """measure_approach (what every run records, with or without constraints) gives bitwise the
    diagnostics of impact_rows_at, and the rows do not change them."""
    state, obstacle, _ = hand_case
    approaches = [approaching_point(state.points, state.point_velocities, obstacle)]
    tau_e = np.array([1.0, -2.0, 3.0, 0.5, 0.0, -1.0])
    for formulation in ("torque", "acceleration"):
        rows, diag = impact_rows_at(state, approaches, tau_e, DT, LIMITS, formulation)
        same = measure_approach(state, approaches, LIMITS)
        assert rows.count == 1 and rows.variable == formulation
        for name in ("energy", "limit", "distance", "velocity", "mass", "jacobian_norm", "link", "s", "row_jacobian"):
            assert getattr(same, name).tobytes() == getattr(diag, name).tobytes(), name


# ----------------------------------------------------------------------------- the variants (ImpactEnergy options)

#: Row values rebuilt independently from Pinocchio at the predicted state agree to rounding of the
#: few products involved (speeds ~1 m/s, limits ~1-3 m/s).
REBUILT_TOL = 1e-9


def _per_link_cases(robot, data, rng, count):
    """Frozen states whose obstacle has approaching parts on at least two links, moving fast."""
    cases = []
    while len(cases) < count:
        state, obstacle, tau_e, _, _ = _frozen_cases(robot, data, rng, 1)[0]
        state = compute_state(robot, data, state.q, 3.0 * state.dq)
        if len(approach_candidates(state.points, state.point_velocities, obstacle)) >= 2:
            cases.append((state, obstacle, tau_e))
    return cases


def test_per_link_rows_bind_every_approaching_link(robot, data, rng, safety_context):
    """per_link: one row per link with an approaching part, at that link's approaching point; the paper's
    single row is the nearest one's. A QP pushing every point toward the obstacle then keeps each
    link's J dq_k+1 within its own sqrt(2 E_lim / m), which the paper's row alone does not always do."""
    per_link = ImpactEnergy(ImpactEnergyConfig(per_link=True), LIMITS)
    paper = ImpactEnergy(ImpactEnergyConfig(), LIMITS)
    paper_misses = 0
    for state, obstacle, tau_e in _per_link_cases(robot, data, rng, 10):
        context = safety_context(state, obstacle)
        context.tau_external = tau_e
        candidates = approach_candidates(state.points, state.point_velocities, obstacle)
        rows, values = per_link.compute(context)
        single, _ = paper.compute(context)
        assert rows.count == len(candidates) == values["impact_rows"] and values["impact_guarded"] == 0
        nearest = min(range(len(candidates)), key=lambda i: candidates[i].distance)
        np.testing.assert_allclose(rows.A[nearest], single.A[0], rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(rows.b[nearest], single.b[0], rtol=1e-12, atol=1e-12)
        # Every point pushed toward the obstacle: tau* = huge torque along each row's normal.
        tau_star = 1e4 * rows.A.sum(axis=0) / np.linalg.norm(rows.A.sum(axis=0))
        for check, expect_held in ((rows, True), (single, False)):
            tau, status = solve(torque_qp(tau_star, EPS, check), SolverConfig(name="daqp"))
            assert status.usable
            dq_next = state.dq + DT * state.mass_matrix_inv @ (tau + tau_e - state.gamma)
            held = []
            for cand in candidates:
                j = cand.direction @ point_jacobian(state.point_jacobians, cand.link, cand.s)
                bound = np.sqrt(2.0 * energy_limit(cand.distance, LIMITS) * (j @ state.mass_matrix_inv @ j))
                held.append(j @ dq_next <= bound + VEL_TOL)
            if expect_held:
                assert all(held)
            else:
                paper_misses += not all(held)
    assert paper_misses > 0, "the cases must include one where a farther link's row matters"


def test_predicted_rows_are_the_limit_at_the_predicted_pose(robot, data, rng, safety_context):
    """predict (with per_link): row i evaluated at the predictor's torque is J' dq' - sqrt(2 E_lim(d') / m')
    of link i's nearest point at the state (q', dq') one explicit step ahead, rebuilt here from Pinocchio;
    so a torque meeting the rows gives E_imp <= E_lim at every link's nearest point of q_k+1."""
    predicted = ImpactEnergy(ImpactEnergyConfig(per_link=True, predict=True, margin=0.1), LIMITS)
    for state, obstacle, tau_e, _, _ in _frozen_cases(robot, data, rng, 8):
        tau_ref = rng.normal(0.0, 50.0, 6)
        context = safety_context(state, obstacle, tau_ref=tau_ref)
        context.tau_external = tau_e
        rows, values = predicted.compute(context)
        ddq = state.mass_matrix_inv @ (tau_ref + tau_e - state.gamma)
        then = compute_state(robot, data, state.q + DT * state.dq + 0.5 * DT * DT * ddq, state.dq + DT * ddq)
        expected = []
        for link in range(robot.n_links):
            s, d = closest_points(then.points, obstacle)
            u = (obstacle - points_at(then.points, s)[link]) / d[link]
            j = u @ point_jacobian(then.point_jacobians, link, s[link])
            limit = np.sqrt(2.0 * 0.9 * energy_limit(d[link], LIMITS) * (j @ then.mass_matrix_inv @ j))
            expected.append(j @ then.dq - limit)
        assert rows.count == robot.n_links == values["impact_rows"]
        np.testing.assert_allclose(rows.A @ tau_ref - rows.b, expected, rtol=0, atol=REBUILT_TOL)


def test_margin_scales_the_speed_limit(robot, data, rng, safety_context):
    """margin m: the paper's row with E_lim (1 - m), i.e. the speed bound times sqrt(1 - m)."""
    for state, obstacle, tau_e, rows, diag in _frozen_cases(robot, data, rng, 5):
        context = safety_context(state, obstacle)
        context.tau_external = tau_e
        margined, _ = ImpactEnergy(ImpactEnergyConfig(margin=0.19), LIMITS).compute(context)
        np.testing.assert_array_equal(margined.A, rows.A)
        np.testing.assert_allclose(rows.b - margined.b, (1.0 - np.sqrt(0.81)) * diag.speed_limit,
                                   rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("solver", SOLVERS)
def test_guard_bounds_the_whole_kinetic_energy_of_the_point(robot, data, rng, safety_context, solver):
    """Below min_jacobian_norm (here every point) a row is replaced by six rows that bound the point's
    kinetic energy 1/2 v^T Lambda v, Lambda = (J M^-1 J^T)^-1, by E_lim: so E_imp in any direction, the
    obstacle's included, stays within E_lim, without using m_ap = 1 / (J_ap M^-1 J_ap^T)."""
    guard = ImpactEnergy(ImpactEnergyConfig(min_jacobian_norm=1e3), LIMITS)
    for state, obstacle, tau_e, _, diag in _frozen_cases(robot, data, rng, 8, near_bound=3.0):
        context = safety_context(state, obstacle)
        context.tau_external = tau_e
        rows, values = guard.compute(context)
        assert rows.count in (2, 4, 6) and values["impact_guarded"] == 1 and np.all(np.isfinite(rows.A))
        tau_star = rng.normal(0.0, 300.0, 6)
        tau, status = solve(torque_qp(tau_star, EPS, rows), SolverConfig(name=solver))
        assert status.usable
        dq_next = state.dq + DT * state.mass_matrix_inv @ (tau + tau_e - state.gamma)
        link, s = int(diag.link[0]) - 1, diag.s[0]
        jacobian = point_jacobian(state.point_jacobians, link, s)
        v = jacobian @ dq_next
        # The axes the guard keeps (GUARD_RANK_TOL): pinv with the same relative cut-off.
        point_energy = 0.5 * v @ np.linalg.pinv(jacobian @ state.mass_matrix_inv @ jacobian.T, rcond=GUARD_RANK_TOL) @ v
        assert point_energy <= diag.limit[0] * (1 + 1e-6) + 1e-9
        j_ap = diag.row_jacobian[0]
        assert 0.5 * (j_ap @ dq_next) ** 2 / (j_ap @ state.mass_matrix_inv @ j_ap) <= point_energy * (1 + 1e-9) + 1e-12


def test_guard_at_a_zero_jacobian_is_finite(robot, data, safety_context):
    """A point whose Jacobian vanishes (p2 at q = 0: on the axes of joints 1 and 2) has infinite m_ap;
    the guard's rows stay finite and every torque meets them (the point cannot move)."""
    state = compute_state(robot, data, np.zeros(6), np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    jacobian = point_jacobian(state.point_jacobians, 1, 0.0)
    assert np.all(jacobian == 0)
    context = safety_context(state, np.array([[0.0, -0.3, state.points[1][2]]]))
    a, b = guard_rows(state, jacobian, 3.0, context)
    assert a.shape == (0, 6) and b.shape == (0,)  # no axis along which the point can move


def test_predict_alone_is_the_papers_link_at_the_predicted_pose(robot, data, rng, safety_context):
    """predict without per_link: one row per obstacle with an approaching point, at the predicted pose's
    nearest point of the approaching point's link (the per-link predicted row of that link)."""
    alone = ImpactEnergy(ImpactEnergyConfig(predict=True), LIMITS)
    every = ImpactEnergy(ImpactEnergyConfig(per_link=True, predict=True), LIMITS)
    for state, obstacle, tau_e, _, diag in _frozen_cases(robot, data, rng, 6):
        context = safety_context(state, obstacle)
        rows, values = alone.compute(context)
        all_links, _ = every.compute(context)
        link = int(diag.link[0]) - 1
        assert rows.count == values["impact_rows"] == 1
        # The same row; one (1, n) and one (6, n) product round differently.
        np.testing.assert_allclose(rows.A[0], all_links.A[link], rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(rows.b[0], all_links.b[link], rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- capsule links
CAPSULE_FD_TOL = 1e-7  # central differences of body-fixed points (conftest.body_point_jacobian_fd) [m/rad]
SUM_ORDER_TOL = 1e-12  # the same products summed in another order (einsum, @): rounding only [m/rad]


def test_capsule_row_uses_the_surface_distance_and_the_axis_jacobian(capsule_robot, capsule_state, rng,
                                                                     random_wire_point, body_point_jacobian_fd):
    """On capsule links the approaching point is the surface point c = p + r u: its distance is |o - p| - r and
    E_lim(d) takes it, while J_ap = u^T J_v(p) bitwise (= u^T J_c of the body-fixed surface point, finite
    differences), so m_ap, v_ap and E_imp are the axis point's."""
    checked = 0
    while checked < 6:
        state = capsule_state(speed=1.5)
        link, point, direction = random_wire_point(state)
        obstacle = point + rng.uniform(0.1, 0.5) * direction
        rows, diag = impact_energy_rows(state, obstacle[None], np.zeros(capsule_robot.nv), DT, LIMITS)
        if not rows.count:
            continue
        found = approaching_point(state.points, state.point_velocities, obstacle, state.radii)
        r = state.radii[found.link]
        gap = obstacle - points_at(state.points[found.link : found.link + 2], np.array([found.s]))[0]
        u = gap / np.linalg.norm(gap)
        assert diag.distance[0] == found.distance == pytest.approx(np.linalg.norm(gap) - r, abs=1e-12)
        assert diag.limit[0] == energy_limit(found.distance, LIMITS)
        j_ap = found.direction @ point_jacobian(state.point_jacobians, found.link, found.s)
        assert diag.row_jacobian[0].tobytes() == j_ap.tobytes()
        fd = body_point_jacobian_fd(capsule_robot, state.q, found.link, obstacle - gap + r * u)
        np.testing.assert_allclose(diag.row_jacobian[0], u @ fd, rtol=0, atol=CAPSULE_FD_TOL)
        checked += 1


def test_capsule_points_of_the_variants_are_the_surface_points(capsule_robot, capsule_state, rng, random_wire_point,
                                                               safety_context, body_point_jacobian_fd):
    """The per-link points of the variants (LinkPoints) on capsules: their Jacobians, which the guard reads, are
    those of the surface points held in their bodies (finite differences), their speed terms u^T J_v of the axis
    points, and their distances |o - p| - r."""
    impact = ImpactEnergy(ImpactEnergyConfig(per_link=True, predict=True), LIMITS)
    for _ in range(3):
        state = capsule_state(speed=1.5)
        link, point, direction = random_wire_point(state)
        context = safety_context(state, point + 0.2 * direction, model=capsule_robot)
        pose, points = impact.points(context)
        assert points.count == capsule_robot.n_links
        jacobians = points.jacobians(pose)
        j, _ = points.speed_terms(pose)
        for n in range(points.count):
            i, s = int(points.link[n]), points.s[n]
            axis = points_at(pose.points[i : i + 2], np.array([s]))[0]
            gap = context.obstacles.centers[0] - axis
            assert points.distance[n] == pytest.approx(np.linalg.norm(gap) - pose.radii[i], abs=1e-12)
            surface = axis + pose.radii[i] * points.direction[n]
            np.testing.assert_allclose(jacobians[n], body_point_jacobian_fd(capsule_robot, pose.q, i, surface),
                                       rtol=0, atol=CAPSULE_FD_TOL)
            np.testing.assert_allclose(j[n], points.direction[n] @ points.axis_jacobians(pose)[n], rtol=0,
                                       atol=SUM_ORDER_TOL)


def test_axis_limit_gives_a_point_on_a_joint_axis_the_row_of_its_neighbours(robot, data, safety_context):
    """p2 lies on the axes of joints 1 and 2 whatever q: J_p = 0 there, so its per-link row at the predicted pose
    is empty (0 <= 0). Yet the points of link 2 next to it, J_p(s) = s u^T (J_3 - J_2), have the E_imp of that
    direction at every s > 0. With axis_limit the row holds it: a torque pushing hard along the row leaves
    E_imp <= (1 - margin) E_lim at s = 1e-4 with the row's direction u (exactly that direction's E_imp), where
    the row without the option lets it reach more than twice E_lim. A human of finite mass keeps the axis row."""
    q, dq = np.array([0.3, 0.4, -0.8, 0.2, 0.5, 0.1]), np.array([0.0, 1.5, -1.0, 0.0, 0.0, 0.0])
    state = compute_state(robot, data, q, dq)
    start, end = state.points[1], state.points[2]
    behind = start - 0.25 * (end - start) / np.linalg.norm(end - start)  # nearest point of link 2: its start
    obstacle = behind + np.cross(end - start, [0.0, 0.0, 1.0]) * 0.1
    context = safety_context(state, obstacle)
    options = dict(per_link=True, predict=True, margin=0.02)
    plain, axis = (ImpactEnergy(ImpactEnergyConfig(**options), LIMITS),
                   ImpactEnergy(ImpactEnergyConfig(**options, axis_limit=True), LIMITS))
    then, points = axis.points(context)
    on = int(np.flatnonzero((points.link == 1) & (points.s == 0.0))[0])
    assert np.all(point_jacobian(then.point_jacobians, 1, 0.0) == 0)
    without, _ = plain.compute(context)
    with_axis, _ = axis.compute(context)
    assert np.all(without.A[on] == 0) and without.b[on] == 0.0 and np.linalg.norm(with_axis.A[on]) > 0
    others = np.arange(without.count) != on
    np.testing.assert_array_equal(with_axis.A[others], without.A[others])
    np.testing.assert_array_equal(with_axis.b[others], without.b[others])
    u, distance = points.direction[on], points.distance[on]
    limit = 0.98 * float(energy_limit(distance, LIMITS))
    push = 1e4 * with_axis.A[on] / np.linalg.norm(with_axis.A[on])
    energies = []
    for rows in (with_axis, without):
        tau, status = solve(torque_qp(push, EPS, rows), SolverConfig(name="daqp"))
        assert status.usable
        dq_next = state.dq + DT * state.mass_matrix_inv @ (tau - state.gamma)
        j = u @ point_jacobian(then.point_jacobians, 1, 1e-4)
        energies.append(0.5 * (j @ dq_next) ** 2 / (j @ then.mass_matrix_inv @ j))
    assert energies[0] <= limit * (1 + 1e-6) and energies[1] > 2 * limit
    # 1/m_H > 0: E_imp near the axis tends to the axis point's 0; the option leaves its row alone.
    finite = safety_context(state, obstacle)
    finite.obstacles = dataclasses.replace(finite.obstacles, inv_mass=np.array([1.0 / 40.0]))
    np.testing.assert_array_equal(axis.compute(finite)[0].A[on], plain.compute(finite)[0].A[on])


def test_impact_rows_refuse_obstacles_of_another_shape_and_a_step_not_positive(robot, data, random_state):
    from safeqp_cli.safety import impact_energy_rows

    state = compute_state(robot, data, *random_state())
    with pytest.raises(ValueError, match=r"obstacles: expected \(K, 3\) points .* got shape \(3, 1\)"):
        impact_energy_rows(state, np.zeros((3, 1)), np.zeros(6), 0.002, LimitsConfig())
    with pytest.raises(ValueError, match=r"dt: the time step must be > 0 \[s\], got -0.002"):
        impact_energy_rows(state, np.array([[0.6, 0.2, 0.15]]), np.zeros(6), -0.002, LimitsConfig())
