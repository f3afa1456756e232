"""qp.py: the per-step QP (eq. 47-52), its closed form and both solvers (docs/method.md, Rows and the QP)."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli import qp as qp_module
from safeqp_cli.config import SolverConfig
from safeqp_cli.qp import QPSolver, QPStatus, acceleration_qp, solve, torque_qp
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import ConstraintRows
from safeqp_cli.tasks import end_point_objective, end_point_weight

EPS = 0.01  # the paper's regularization
SOLVERS = ("clarabel", "daqp")
ROW_TOL = 1e-6  # solver feasibility 1e-8 relative to the problem scale (~1e2 N m) on unit-norm rows [N m]
# Accuracy of the minimiser [N m], per solver. DAQP is an active-set method: exact up to rounding.
# Clarabel (interior point) stops at a relative duality gap of 1e-8 on objectives ~1e5 N^2 m^2, which leaves
# the minimiser off by up to ~1e-3 N m when a row is nearly active (measured over 1000 random problems).
SOLUTION_TOL = {"daqp": 1e-8, "clarabel": 5e-3}
# Torque from the acceleration QP [N m]: its Hessian 2 (1 + eps) M^2 has condition up to ~1e7, costing digits.
ACC_TOL = {"daqp": 1e-6, "clarabel": 5e-3}
# Part of a DAQP correction off its expected direction, relative to the torque it corrects: the correction is
# a difference of torques of ~50 N m, exact up to their rounding (~1e-16 relative) amplified by the condition
# of W (~1e3 here).
DIRECTION_TOL = 1e-12


def _random_feasible_rows(rng, nv=6, scale=100.0):
    """1..6 random rows that a random point x0 satisfies with random slack (so the problem is feasible)."""
    m = int(rng.integers(1, 7))
    a = rng.normal(size=(m, nv))
    x0 = rng.normal(0.0, scale, nv)
    b = a @ x0 + rng.exponential(scale / 2, m) * np.linalg.norm(a, axis=1)
    return ConstraintRows(a, b, "torque"), x0


def _objective(tau_star, x):
    return np.sum((tau_star - x) ** 2) + EPS * np.sum(x**2)


@pytest.mark.parametrize("solver", SOLVERS)
def test_random_feasible_problems(rng, solver):
    """On random feasible problems both solvers return SOLVED, satisfy every row to solver tolerance, are
    no worse than the known feasible point, and agree with each other."""
    cfg = SolverConfig(name=solver)
    other = SolverConfig(name=[s for s in SOLVERS if s != solver][0])
    for _ in range(40):
        rows, x0 = _random_feasible_rows(rng)
        tau_star = rng.normal(0.0, 150.0, 6)
        problem = torque_qp(tau_star, EPS, rows)
        x, status = solve(problem, cfg)
        assert status is QPStatus.SOLVED
        slack = (rows.A @ x - rows.b) / np.linalg.norm(rows.A, axis=1)
        assert np.all(slack <= ROW_TOL)
        assert _objective(tau_star, x) <= _objective(tau_star, x0) + ROW_TOL
        y, _ = solve(problem, other)
        np.testing.assert_allclose(x, y, rtol=0, atol=SOLUTION_TOL["clarabel"])


def test_no_rows_is_closed_form_bitwise(rng):
    """Without rows the solution is exactly tau*/(1 + eps) (bitwise ==, no solver involved), for both solvers.
    Many draws: a near-equivalent formula such as 2 tau* (1 / (2 (1 + eps))) differs in ~1 value in 1500."""
    for solver in SOLVERS:
        for _ in range(1000):
            tau_star = rng.normal(0.0, 200.0, 6)
            x, status = solve(torque_qp(tau_star, EPS, ConstraintRows.empty(6, "torque")), SolverConfig(name=solver))
            assert status is QPStatus.SOLVED
            assert np.all(x == tau_star / (1 + EPS))


def test_qp_matrices_are_the_papers():
    """Torque form (48): Q = 2 (1 + eps) I and f = -2 tau*."""
    tau_star = np.arange(6.0) - 2.5
    problem = torque_qp(tau_star, EPS, ConstraintRows.empty(6, "torque"))
    np.testing.assert_array_equal(problem.H, 2 * (1 + EPS) * np.eye(6))
    np.testing.assert_array_equal(problem.f, -2 * tau_star)


@pytest.mark.parametrize("solver", SOLVERS)
def test_single_row_is_the_projection(rng, solver):
    """One row a x <= b: x = t - max(0, a.t - b) a / |a|^2 with t = tau*/(1 + eps), both when the row is
    active (a.t > b) and inactive."""
    cfg = SolverConfig(name=solver)
    for active in (True, False) * 10:
        a = rng.normal(size=6) * rng.uniform(1e-3, 10.0)
        tau_star = rng.normal(0.0, 150.0, 6)
        t = tau_star / (1 + EPS)
        shift = rng.uniform(1.0, 100.0) * np.linalg.norm(a)
        b = a @ t - shift if active else a @ t + shift
        x, status = solve(torque_qp(tau_star, EPS, ConstraintRows(a[None], np.array([b]), "torque")), cfg)
        assert status is QPStatus.SOLVED
        expected = t - max(0.0, a @ t - b) * a / (a @ a)
        np.testing.assert_allclose(x, expected, rtol=0, atol=SOLUTION_TOL[solver])


@pytest.mark.parametrize("solver", SOLVERS)
def test_acceleration_qp_maps_to_torque_qp(robot, data, rng, random_state, solver):
    """The acceleration QP (x = ddq, tau = M ddq + c) gives the same torque as the torque QP with the rows
    mapped: A_tau = A_acc M^-1, b_tau = b_acc + A_acc M^-1 c; without rows its torque is tau*/(1 + eps)."""
    cfg = SolverConfig(name=solver)
    for _ in range(10):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        m, minv = state.mass_matrix, state.mass_matrix_inv
        c = state.gamma - rng.normal(0.0, 5.0, 6)
        tau_star = rng.normal(0.0, 100.0, 6)
        torque_rows, _ = _random_feasible_rows(rng)
        # Acceleration rows whose torque image is torque_rows: A_acc = A_tau M, b_acc = b_tau - A_tau c.
        acc_rows = ConstraintRows(torque_rows.A @ m, torque_rows.b - torque_rows.A @ c, "acceleration")
        mapped = ConstraintRows(acc_rows.A @ minv, acc_rows.b + acc_rows.A @ minv @ c, "torque")
        ddq, status = solve(acceleration_qp(tau_star, EPS, m, c, acc_rows), cfg)
        assert status is QPStatus.SOLVED
        tau, status = solve(torque_qp(tau_star, EPS, mapped), cfg)
        assert status is QPStatus.SOLVED
        np.testing.assert_allclose(m @ ddq + c, tau, rtol=0, atol=ACC_TOL[solver])

        ddq_free, _ = solve(acceleration_qp(tau_star, EPS, m, c, ConstraintRows.empty(6, "acceleration")), cfg)
        np.testing.assert_allclose(m @ ddq_free + c, tau_star / (1 + EPS), rtol=0, atol=ACC_TOL[solver])


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_pair_is_reported(rng, solver):
    """a x <= -1 together with -a x <= -1 has no solution: the status is INFEASIBLE (not usable), no exception."""
    a = rng.normal(size=6)
    rows = ConstraintRows(np.vstack([a, -a]), np.array([-1.0, -1.0]), "torque")
    _, status = solve(torque_qp(rng.normal(0.0, 100.0, 6), EPS, rows), SolverConfig(name=solver))
    assert status is QPStatus.INFEASIBLE
    assert not status.usable


def test_zero_rows(rng):
    """A zero row with b >= 0 is always true and dropped (closed form, bitwise); with b < 0 it is infeasible."""
    tau_star = rng.normal(0.0, 100.0, 6)
    x, status = solve(torque_qp(tau_star, EPS, ConstraintRows(np.zeros((1, 6)), np.array([0.0]), "torque")),
                      SolverConfig())
    assert status is QPStatus.SOLVED and np.all(x == tau_star / (1 + EPS))
    x, status = solve(torque_qp(tau_star, EPS, ConstraintRows(np.zeros((1, 6)), np.array([-1.0]), "torque")),
                      SolverConfig())
    assert status is QPStatus.INFEASIBLE and np.all(np.isnan(x))


@pytest.mark.parametrize("solver", ["clarabel", "daqp"])
def test_a_row_zero_up_to_round_off_is_dropped_beside_a_binding_row(rng, solver):
    """A force map of round-off size (|a| = 1e-16) beside F_safe = 150 N is a zero row: dropped, so the binding
    row's optimum is the one without it (each solver solves it); with b < 0 it is infeasible."""
    from safeqp_cli.qp import VACUOUS_BOUND

    tau_star = np.full(6, 50.0)
    binding = ConstraintRows(np.eye(6)[:1], np.array([10.0]), "torque")
    tiny = ConstraintRows(1e-16 * rng.normal(size=(1, 6)), np.array([150.0]), "torque")
    assert 150.0 > VACUOUS_BOUND * np.linalg.norm(tiny.A)
    config = SolverConfig(name=solver)
    alone, status_alone = solve(torque_qp(tau_star, EPS, binding), config)
    both, status = solve(torque_qp(tau_star, EPS, binding.stack(tiny)), config)
    assert status is status_alone is QPStatus.SOLVED and both.tobytes() == alone.tobytes()
    negative = ConstraintRows(tiny.A, np.array([-150.0]), "torque")
    assert solve(torque_qp(tau_star, EPS, binding.stack(negative)), config)[1] is QPStatus.INFEASIBLE


def test_solver_exception_is_reported_not_raised(monkeypatch):
    """A solver raising (Clarabel's PanicException derives from BaseException) gives SOLVER_ERROR and NaN."""

    class Panic(BaseException):
        pass

    def panicking(*_args):
        raise Panic("boom")

    monkeypatch.setattr(qp_module._ClarabelWorkspace, "solve", panicking)
    # A binding row (the unconstrained minimiser 0 violates x_1 <= -10), so the solver must be called.
    rows = ConstraintRows(np.eye(6)[:1], np.array([-10.0]), "torque")
    x, status = solve(torque_qp(np.zeros(6), EPS, rows), SolverConfig(name="clarabel"))
    assert status is QPStatus.SOLVER_ERROR and not status.usable
    assert np.all(np.isnan(x))


SOLVER_AGREEMENT = 1e-6  # Clarabel (tol 1e-8 on unit-norm rows) and DAQP (exact active set) on torques ~1e2 N m [N m]


def test_clarabel_and_daqp_agree_on_recorded_qps(robot):
    """The QPs a constrained run actually solved, rebuilt from its trace, give the same torque with
    Clarabel and DAQP (and the recorded torque)."""
    from safeqp_cli import Scenario, simulate
    from safeqp_cli.config import Config, with_overrides
    from safeqp_cli.robot import compute_state, wire_points
    from safeqp_cli.safety import build_constraints
    from safeqp_cli.simulation import safety_step

    q0 = (1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516)
    goal = (-1.667532, -0.327314, 0.220748)
    config = with_overrides(Config(), "simulation", duration=1.6)
    free = simulate(config, Scenario(q0, goal), False, robot=robot)
    points = wire_points(robot, robot.create_data(), free.q[500])
    obstacle = points[3] + 0.5 * (points[4] - points[3])
    trace = simulate(config, Scenario(q0, goal, [obstacle]), True, robot=robot)
    binding = np.flatnonzero(np.abs(trace.tau_qp - trace.tau_des / (1 + EPS)).max(axis=1) > 1e-6)
    assert len(binding) >= 10, "the scenario must exercise the solver"
    data = robot.create_data()
    clarabel, daqp = QPSolver(SolverConfig(name="clarabel")), QPSolver(SolverConfig(name="daqp"))
    for k in binding:
        state = compute_state(robot, data, trace.q[k], trace.dq[k])
        rows = safety_step(state, np.array([obstacle]), config, build_constraints(config)).rows
        qp = torque_qp(trace.tau_des[k], EPS, rows)
        x_c, s_c = clarabel.solve(qp)
        x_d, s_d = daqp.solve(qp)
        assert s_c.usable and s_d.usable
        np.testing.assert_allclose(x_c, x_d, rtol=0, atol=SOLVER_AGREEMENT)
        np.testing.assert_allclose(x_c, trace.tau_qp[k], rtol=0, atol=SOLVER_AGREEMENT)


def test_solve_torque_matches_solve_bitwise(rng):
    """The no-row shortcut of QPSolver.solve_torque is bitwise the QP's closed form; with rows it is solve()."""
    solver = QPSolver(SolverConfig())
    for _ in range(20):
        tau_star = rng.uniform(-320, 320, 6)
        empty = ConstraintRows.empty(6, "torque")
        fast, status = solver.solve_torque(tau_star, EPS, empty)
        slow, _ = solver.solve(torque_qp(tau_star, EPS, empty))
        assert status is QPStatus.SOLVED and fast.tobytes() == slow.tobytes()
    row = ConstraintRows(np.eye(6)[:1], np.array([-10.0]), "torque")
    a, _ = solver.solve_torque(np.zeros(6), EPS, row)
    b, _ = QPSolver(SolverConfig()).solve(torque_qp(np.zeros(6), EPS, row))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


# Three rows x_i <= 0 that all bind at tau* = 100 (the unconstrained minimiser is tau*/(1 + eps) > 0): an
# active-set method needs one iteration per row it adds plus one to confirm, an interior-point method a
# handful (measured: the smallest caps that give SOLVED are 5 for DAQP and 6 for Clarabel at the default
# tolerance), so a cap of one iteration cannot reach the optimum.
CAPPED_ITERATIONS = 1
# One unit-norm row that the unconstrained minimiser violates by VIOLATION [N m]; a tolerance above it
# lets a solver stop far from the optimum, the default 1e-8 does not.
VIOLATION = 0.5
LOOSE_TOLERANCE = 1.0
# Error of the raw solver output (before the polish) at the default tolerance [N m]: DAQP is exact,
# Clarabel stops ~7e-5 inside the row (measured); a loose tolerance costs at least VIOLATION / 2 (measured:
# DAQP returns the unconstrained minimiser, 0.5 off; Clarabel stops ~0.8 inside).
DEFAULT_TOLERANCE_ERROR = 1e-3


@pytest.mark.parametrize("solver", SOLVERS)
def test_iteration_cap_reaches_the_solver(solver):
    """SolverConfig.max_iter is passed to the solver: a QP with three binding rows is SOLVED with the default
    cap and reported as MAX_ITERATIONS (not usable) with max_iter = 1. Guards a backend ignoring the cap."""
    rows = ConstraintRows(np.eye(6)[:3], np.zeros(3), "torque")
    problem = torque_qp(np.full(6, 100.0), EPS, rows)
    x, status = solve(problem, SolverConfig(name=solver))
    assert status is QPStatus.SOLVED
    np.testing.assert_allclose(x, np.r_[np.zeros(3), np.full(3, 100.0 / (1 + EPS))], rtol=0, atol=SOLUTION_TOL[solver])
    _, status = solve(problem, SolverConfig(name=solver, max_iter=CAPPED_ITERATIONS))
    assert status is QPStatus.MAX_ITERATIONS and not status.usable


@pytest.mark.parametrize("solver", SOLVERS)
def test_tolerance_reaches_the_solver(solver):
    """SolverConfig.tolerance is passed to the solver: with a tolerance above a row's violation by the
    unconstrained minimiser the solver's own output is off the optimum by at least half that violation, at the
    default tolerance it is accurate. Checked on the workspace's raw output: the polish that QPSolver.solve
    applies afterwards would turn DAQP's loose answer (the row violated within tolerance) into the exact one."""
    tau_star = np.full(6, 100.0)
    t = tau_star / (1 + EPS)
    a, b = np.eye(6)[:1], np.array([t[0] - VIOLATION])
    problem = torque_qp(tau_star, EPS, ConstraintRows(a, b, "torque"))
    optimum = np.r_[b, t[1:]]
    errors = {}
    for tolerance in (SolverConfig().tolerance, LOOSE_TOLERANCE):
        x, status = qp_module._WORKSPACES[solver](SolverConfig(name=solver, tolerance=tolerance)).solve(problem, a, b)
        assert status is QPStatus.SOLVED
        errors[tolerance] = np.abs(x - optimum).max()
    assert errors[SolverConfig().tolerance] <= DEFAULT_TOLERANCE_ERROR
    assert errors[LOOSE_TOLERANCE] >= VIOLATION / 2


# The polish's wrong candidate: row 2 is inactive at the optimum x* (which row 1 fixes) by a slack of
# POLISH_SLACK_REL (1 + max |x*|), far below the candidate slack ACTIVE_SLACK (1 + max |x|), and at an angle
# with sine POLISH_ROW_SINE to row 1. Forcing row 2 to equality moves x along row 1's plane by
# slack / sine (~0.11 N m here), so the polished point is far from x*, with a negative multiplier on row 2.
POLISH_SLACK_REL = 1e-7
POLISH_ROW_SINE = 1e-4
# The returned minimiser vs x* [N m]: with the polish rejected it is the solver's own output, exact for DAQP,
# ~1e-7 for Clarabel (measured: 9e-8; the nearly parallel rows pin Clarabel to row 1's plane), while the
# wrongly polished point is ~0.11 off: a tolerance between the two tells them apart.
POLISH_OPTIMUM_TOL = 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
def test_polish_rejects_an_inactive_candidate_row(solver):
    """A row inactive at the optimum but within the polish's candidate slack of the solver's solution makes
    the active-set KKT system give it a negative multiplier: the polish must then be discarded and the
    returned minimiser is still the true optimum (closed form: the projection onto the active row, which the
    inactive row's slack shows feasible). Guards the multiplier sign test of qp._polish; also checks that the
    situation arises (the row is a candidate for this solver's solution, its multiplier negative)."""
    tau_star = np.array([120.0, -80.0, 60.0, 40.0, -30.0, 90.0])
    t = tau_star / (1 + EPS)
    e1, e2 = np.eye(6)[0], np.eye(6)[1]
    a1, b1 = e1, t[0] - 10.0  # binds: t violates it by 10 N m
    optimum = np.r_[b1, t[1:]]  # projection of t onto row 1
    slack = POLISH_SLACK_REL * (1 + np.abs(optimum).max())
    a2 = np.sqrt(1 - POLISH_ROW_SINE**2) * e1 + POLISH_ROW_SINE * e2  # unit norm, nearly parallel to row 1
    b2 = a2 @ optimum + slack  # inactive at the optimum by `slack`
    a, b = np.vstack([a1, a2]), np.array([b1, b2])
    problem = torque_qp(tau_star, EPS, ConstraintRows(a, b, "torque"))

    # The situation: row 2 is a polish candidate at the solver's own solution ...
    raw, status = qp_module._WORKSPACES[solver](SolverConfig(name=solver)).solve(problem, a, b)
    assert status is QPStatus.SOLVED
    assert b2 - a2 @ raw < qp_module.ACTIVE_SLACK * (1 + np.abs(raw).max())
    # ... and on both rows' equality (x* moved by slack / sine along e2) its multiplier is negative.
    both = optimum + slack / POLISH_ROW_SINE * e2
    np.testing.assert_allclose(a @ both, b, rtol=0, atol=1e-12 * (1 + np.abs(b).max()))
    multipliers = np.linalg.solve(a @ a.T, -a @ (problem.H @ both + problem.f))
    assert multipliers[1] < 0
    assert np.abs(both - optimum).max() > 10 * POLISH_OPTIMUM_TOL

    x, status = solve(problem, SolverConfig(name=solver))
    assert status is QPStatus.SOLVED
    np.testing.assert_allclose(x, optimum, rtol=0, atol=POLISH_OPTIMUM_TOL)


# ----------------------------------------------------------------------------- torque limits inside the QP, slack

#: Slack that counts as zero [N m]: interior-point solutions meet rows to the solver tolerance.
SLACK_ZERO = 1e-6


def _box(limit: float = 320.0) -> ConstraintRows:
    return ConstraintRows(np.vstack([np.eye(6), -np.eye(6)]), np.full(12, limit), "torque")


@pytest.mark.parametrize("name", ["clarabel", "daqp"])
def test_slack_is_zero_whenever_the_rows_can_hold(rng, name):
    """Rows that hold together with the torque limits: solve_within returns the hard QP's minimiser,
    inside the limits, with every row met (no slack)."""
    solver = QPSolver(SolverConfig(name=name))
    for _ in range(20):
        rows = ConstraintRows(rng.normal(size=(3, 6)), rng.uniform(1.0, 50.0, 3), "torque")  # tau = 0 is inside
        tau_star = rng.uniform(-320.0, 320.0, 6) * 3
        x, status = solver.solve_within(torque_qp(tau_star, EPS, rows), _box(), 1e5)
        hard, _ = QPSolver(SolverConfig(name=name)).solve(torque_qp(tau_star, EPS, rows.stack(_box())))
        assert status.usable
        assert rows.largest_violation(x) <= SLACK_ZERO and np.abs(x).max() <= 320.0 + SLACK_ZERO
        np.testing.assert_allclose(x, hard, rtol=0, atol=SOLUTION_TOL[name])


@pytest.mark.parametrize("name", ["clarabel", "daqp"])
def test_rows_that_cannot_hold_are_softened_to_the_least_violation(name):
    """tau_1 >= 400 N m cannot hold under |tau| <= 320 N m: the softened QP keeps the limit and violates
    the row by the least possible, 80 N m, instead of failing."""
    solver = QPSolver(SolverConfig(name=name))
    rows = ConstraintRows(-np.eye(6)[:1], np.array([-400.0]), "torque")
    x, status = solver.solve_within(torque_qp(np.zeros(6), EPS, rows), _box(), 1e5)
    assert status.usable
    assert x[0] == pytest.approx(320.0, abs=1e-4) and np.abs(x[1:]).max() <= 1e-4
    assert rows.largest_violation(x) == pytest.approx(80.0, abs=1e-4)
    _, hard = solver.solve(torque_qp(np.zeros(6), EPS, rows.stack(_box())))
    assert hard is QPStatus.INFEASIBLE


def test_largest_violation_is_in_torque_units():
    """(A tau - b) / |A|: a row scaled by any positive factor gives the same violation."""
    row = ConstraintRows(np.array([[3.0, 4.0, 0, 0, 0, 0]]), np.array([5.0]), "torque")
    tau = np.array([3.0, 4.0, 0, 0, 0, 0])  # A tau = 25, 20 over b, |A| = 5
    assert row.largest_violation(tau) == pytest.approx(4.0)
    scaled = ConstraintRows(1e-3 * row.A, 1e-3 * row.b, "torque")
    assert scaled.largest_violation(tau) == pytest.approx(4.0)
    assert row.largest_violation(np.zeros(6)) == 0.0


# ----------------------------------------------------------------------------- objectives of several tasks


class _Term:
    """A task with a fixed term (H, c)."""

    def __init__(self, hessian, c):
        self.term = (hessian, c)

    def compute_qp_objective(self, context):
        return self.term


def _null_space_like_hessian(rng, weight: float = 3.0) -> np.ndarray:
    """2 w P for a random rank-3 orthogonal projector P: PSD and singular, as an added task's Hessian."""
    basis = np.linalg.qr(rng.normal(size=(6, 3)))[0]
    return 2.0 * weight * basis @ basis.T


def test_task_objective_sums_the_terms_in_order(rng):
    """task_objective adds the terms: Hessians given as floats (multiples of I) stay a float, a matrix makes the sum a
    matrix; the first term alone is returned as it is."""
    c1, c2, c3 = rng.normal(size=(3, 6))
    h3 = _null_space_like_hessian(rng)
    hessian, c = qp_module.task_objective((_Term(2.02, c1),), None)
    assert hessian == 2.02 and c is c1
    hessian, c = qp_module.task_objective((_Term(2.02, c1), _Term(1.0, c2)), None)
    assert hessian == 3.02 and not isinstance(hessian, np.ndarray)
    np.testing.assert_array_equal(c, c1 + c2)
    hessian, c = qp_module.task_objective((_Term(2.02, c1), _Term(1.0, c2), _Term(h3, c3)), None)
    np.testing.assert_array_equal(hessian, 3.02 * np.eye(6) + h3)
    np.testing.assert_array_equal(c, c1 + c2 + c3)


@pytest.mark.parametrize("solver", SOLVERS)
def test_general_objective_in_both_forms(robot, data, rng, random_state, solver):
    """An objective with an added task's Hessian (2 (1 + eps) I + 2 w P): without rows its minimiser is the linear
    solve -H^-1 c; with rows both solvers agree and the rows hold; the acceleration form gives the same torque; the
    torque limits inside the QP (solve_within) hold with the rows."""
    cfg, other = SolverConfig(name=solver), SolverConfig(name=[s for s in SOLVERS if s != solver][0])
    for _ in range(10):
        hessian = end_point_weight(EPS) * np.eye(6) + _null_space_like_hessian(rng)
        c = rng.normal(0.0, 200.0, 6)
        free, status = solve(qp_module.objective_qp((hessian, c), ConstraintRows.empty(6, "torque")), cfg)
        assert status is QPStatus.SOLVED
        # The gradient H x + c, entries ~1e3, of a solve with condition number (1 + eps + 2 w) / (1 + eps) ~ 7:
        # rounding only.
        np.testing.assert_allclose(hessian @ free + c, 0.0, rtol=0, atol=1e-10)

        rows, x0 = _random_feasible_rows(rng)
        x, status = solve(qp_module.objective_qp((hessian, c), rows), cfg)
        assert status is QPStatus.SOLVED and rows.largest_violation(x) <= ROW_TOL
        objective = lambda y: 0.5 * y @ hessian @ y + c @ y  # noqa: E731
        assert objective(x) <= objective(x0) + ROW_TOL
        np.testing.assert_allclose(x, solve(qp_module.objective_qp((hessian, c), rows), other)[0], rtol=0,
                                   atol=SOLUTION_TOL["clarabel"])

        state = compute_state(robot, data, *random_state())
        m, offset = state.mass_matrix, state.gamma - rng.normal(0.0, 5.0, 6)
        acc_rows = ConstraintRows(rows.A @ m, rows.b - rows.A @ offset, "acceleration")
        ddq, status = solve(qp_module.objective_qp((hessian, c), acc_rows, m, offset), cfg)
        assert status is QPStatus.SOLVED
        np.testing.assert_allclose(m @ ddq + offset, x, rtol=0, atol=ACC_TOL[solver])

        limited, status = QPSolver(cfg).solve_within(qp_module.objective_qp((hessian, c), rows), _box(100.0), 1e5)
        assert status.usable and np.abs(limited).max() <= 100.0 + SLACK_ZERO


def test_a_binding_speed_row_is_met_with_a_change_of_acceleration_along_m_inverse_squared(robot, data, rng):
    """The torque-norm QP meets one binding row a tau <= b, a = dt J_p M^-1, with Delta tau parallel to a^T:
    its change of acceleration M^-1 Delta tau is parallel to M^-1 M^-1 J_p^T, not to the dynamically consistent
    M^-1 J_p^T, so each mode of M^-1 gets lambda^2 instead of lambda and the modes of small inertia a larger
    share (docs/method.md, the joint-velocity limit)."""
    dt = 0.002
    for _ in range(5):
        state = compute_state(robot, data, rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.0, 6))
        j_p = rng.normal(size=6)
        a = dt * j_p @ state.mass_matrix_inv
        tau_star = 50.0 * a / np.linalg.norm(a)
        free = tau_star / (1 + EPS)
        rows = ConstraintRows(a[None], np.array([a @ free - 1e-3]), "torque")  # binds: asks 1 mm/s less
        tau, status = solve(torque_qp(tau_star, EPS, rows), SolverConfig(name="daqp"))
        assert status.usable and a @ tau == pytest.approx(rows.b[0], abs=1e-12)
        change = state.mass_matrix_inv @ (tau - free)
        whip = state.mass_matrix_inv @ state.mass_matrix_inv @ j_p
        consistent = state.mass_matrix_inv @ j_p
        cosine = abs(change @ whip) / (np.linalg.norm(change) * np.linalg.norm(whip))
        assert cosine == pytest.approx(1.0, abs=1e-9)
        # Along the mode of smallest inertia (the eigenvector of M^-1 with the largest eigenvalue) the change
        # has a larger share than the dynamically consistent one: lambda^2 against lambda per mode.
        _, modes = np.linalg.eigh(state.mass_matrix_inv)
        light = modes[:, -1]
        share = abs(light @ change) / np.linalg.norm(change)
        assert share > abs(light @ consistent) / np.linalg.norm(consistent)


def test_inertia_metric_is_m_inverse_with_mean_eigenvalue_one(robot, data, random_state):
    """W = n M^-1 / tr(M^-1): symmetric, positive definite, proportional to M^-1, trace n."""
    for _ in range(5):
        state = compute_state(robot, data, *random_state())
        w = qp_module.inertia_metric(state.mass_matrix_inv)
        np.testing.assert_array_equal(w, w.T)
        assert np.trace(w) == pytest.approx(6.0, rel=1e-12)
        assert np.linalg.eigvalsh(w).min() > 0
        ratio = w / state.mass_matrix_inv
        np.testing.assert_allclose(ratio, ratio[0, 0], rtol=1e-12)


def test_inertia_metric_keeps_the_minimiser_bitwise(robot, data, rng, random_state):
    """Weighed by W, the paper's objective keeps its minimiser tau*/(1 + eps) bit for bit, so rows that do
    not bind return the closed form of the torque norm's QP, with either solver."""
    for _ in range(5):
        state = compute_state(robot, data, *random_state())
        tau_star = rng.normal(0.0, 100.0, 6)
        free = tau_star / (1 + EPS)
        rows = ConstraintRows(rng.normal(size=(3, 6)), np.full(3, 1e9), "torque")  # far from binding
        weighed = qp_module.objective_qp(end_point_objective(tau_star, EPS), rows,
                                         metric=qp_module.inertia_metric(state.mass_matrix_inv))
        np.testing.assert_array_equal(weighed.unconstrained_minimizer(), free)
        for name in SOLVERS:
            x, status = solve(weighed, SolverConfig(name=name))
            assert status is QPStatus.SOLVED
            np.testing.assert_array_equal(x, free)


@pytest.mark.parametrize("solver", SOLVERS)
def test_inertia_metric_meets_a_binding_speed_row_with_a_dynamically_consistent_change(robot, data, rng, solver):
    """Under W = M^-1 (scaled) one binding row a tau <= b, a = dt J_p M^-1, is met by the W-projection
    tau = t - (a.t - b) W^-1 a / (a W^-1 a^T): Delta tau along J_p^T, and the change of acceleration
    M^-1 Delta tau along the dynamically consistent M^-1 J_p^T (the torque norm gives M^-2 J_p^T, the test
    above); the mode of smallest inertia then gets a smaller share than under the torque norm."""
    dt = 0.002
    cfg = SolverConfig(name=solver)
    for _ in range(5):
        state = compute_state(robot, data, rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.0, 6))
        minv = state.mass_matrix_inv
        j_p = rng.normal(size=6)
        a = dt * j_p @ minv
        tau_star = 50.0 * a / np.linalg.norm(a)
        free = tau_star / (1 + EPS)
        rows = ConstraintRows(a[None], np.array([a @ free - 1e-3]), "torque")  # binds: asks 1 mm/s less
        metric = qp_module.inertia_metric(minv)
        tau, status = solve(qp_module.objective_qp(end_point_objective(tau_star, EPS), rows, metric=metric), cfg)
        assert status.usable
        w_inv_a = np.linalg.solve(metric, a)
        expected = free - (a @ free - rows.b[0]) * w_inv_a / (a @ w_inv_a)
        np.testing.assert_allclose(tau, expected, rtol=0, atol=SOLUTION_TOL[solver])
        change = tau - free
        if solver == "daqp":  # the direction itself, to rounding (Clarabel's is within its accuracy above)
            along = (change @ j_p) / (j_p @ j_p) * j_p
            assert np.linalg.norm(change - along) <= DIRECTION_TOL * np.linalg.norm(free)
        _, modes = np.linalg.eigh(minv)
        light = modes[:, -1]
        torque_norm_change = minv @ a  # M^-1 Delta tau of the torque norm, up to scale: M^-1 a^T
        assert abs(light @ minv @ change) / np.linalg.norm(minv @ change) < \
            abs(light @ torque_norm_change) / np.linalg.norm(torque_norm_change)


@pytest.mark.parametrize("solver", SOLVERS)
def test_inertia_metric_in_the_acceleration_form_gives_the_torque_forms_torque(robot, data, rng, random_state,
                                                                              solver):
    """Weighed by W, the acceleration QP (tau = M ddq + c) and the torque QP with the rows mapped give one
    torque, as without the metric."""
    cfg = SolverConfig(name=solver)
    for _ in range(10):
        state = compute_state(robot, data, *random_state())
        m, minv = state.mass_matrix, state.mass_matrix_inv
        metric = qp_module.inertia_metric(minv)
        c = state.gamma - rng.normal(0.0, 5.0, 6)
        tau_star = rng.normal(0.0, 100.0, 6)
        torque_rows, _ = _random_feasible_rows(rng)
        acc_rows = ConstraintRows(torque_rows.A @ m, torque_rows.b - torque_rows.A @ c, "acceleration")
        mapped = ConstraintRows(acc_rows.A @ minv, acc_rows.b + acc_rows.A @ minv @ c, "torque")
        objective = end_point_objective(tau_star, EPS)
        ddq, status = solve(qp_module.objective_qp(objective, acc_rows, m, c, metric), cfg)
        assert status is QPStatus.SOLVED
        tau, status = solve(qp_module.objective_qp(objective, mapped, metric=metric), cfg)
        assert status is QPStatus.SOLVED
        np.testing.assert_allclose(m @ ddq + c, tau, rtol=0, atol=ACC_TOL[solver])


def _task_objective(rng):
    """The paper's term plus an added task's (``_null_space_like_hessian``): (h I + 2 w P, c), h = 2 (1 + eps)."""
    return end_point_weight(EPS) * np.eye(6) + _null_space_like_hessian(rng), rng.normal(0.0, 100.0, 6)


#: The weighed Hessian against H + h (W - I) written out, and the matrix form of H = h I against the float form:
#: the same products in another order, entries ~1-10 (f ~1e2-1e3), so rounding only.
HESSIAN_TOL, GRADIENT_TOL = 1e-12, 1e-9


@pytest.mark.parametrize("solver", SOLVERS)
def test_inertia_metric_with_added_tasks_weighs_the_end_point_term_around_the_same_minimiser(
        robot, data, rng, random_state, solver):
    """With a matrix Hessian H = h I + sum H_i the metric replaces the end-point term's I alone:
    H_W = H + h (W - I), around the same minimiser -H^-1 c (bit for bit, as the torque norm's QP computes
    it); a binding row is met by the H_W-projection; for H = h I as a matrix it is the float form's QP."""
    cfg = SolverConfig(name=solver)
    h = end_point_weight(EPS)
    for _ in range(5):
        state = compute_state(robot, data, *random_state())
        metric = qp_module.inertia_metric(state.mass_matrix_inv)
        hessian, c = _task_objective(rng)
        far = ConstraintRows(rng.normal(size=(3, 6)), np.full(3, 1e9), "torque")
        weighed = qp_module.objective_qp((hessian, c), far, metric=metric, metric_weight=h)
        plain = qp_module.objective_qp((hessian, c), far)
        np.testing.assert_array_equal(weighed.unconstrained_minimizer(), plain.unconstrained_minimizer())
        x, status = solve(weighed, cfg)
        assert status is QPStatus.SOLVED
        np.testing.assert_array_equal(x, plain.unconstrained_minimizer())
        np.testing.assert_allclose(weighed.H, hessian + h * (metric - np.eye(6)), rtol=0, atol=HESSIAN_TOL)
        assert np.linalg.eigvalsh(weighed.H).min() > 0.0
        free = plain.unconstrained_minimizer()
        a = rng.normal(size=6)
        rows = ConstraintRows(a[None], np.array([a @ free - 1.0]), "torque")  # binds: 1 N m less along a
        tau, status = solve(qp_module.objective_qp((hessian, c), rows, metric=metric, metric_weight=h), cfg)
        assert status.usable
        h_inv_a = np.linalg.solve(weighed.H, a)
        expected = free - (a @ free - rows.b[0]) * h_inv_a / (a @ h_inv_a)
        np.testing.assert_allclose(tau, expected, rtol=0, atol=SOLUTION_TOL[solver])
        identity = qp_module.objective_qp((h * np.eye(6), c), rows, metric=metric, metric_weight=h)
        scalar = qp_module.objective_qp((h, c), rows, metric=metric)
        np.testing.assert_allclose(identity.H, scalar.H, rtol=0, atol=HESSIAN_TOL)
        np.testing.assert_allclose(identity.f, scalar.f, rtol=0, atol=GRADIENT_TOL)


def test_inertia_metric_with_added_tasks_in_the_acceleration_form_gives_the_torque_forms_torque(
        robot, data, rng, random_state):
    """With a matrix Hessian too, the weighed acceleration QP and the weighed torque QP give one torque."""
    cfg = SolverConfig(name="daqp")
    for _ in range(5):
        state = compute_state(robot, data, *random_state())
        m, minv = state.mass_matrix, state.mass_matrix_inv
        metric, objective = qp_module.inertia_metric(minv), _task_objective(rng)
        offset = state.gamma - rng.normal(0.0, 5.0, 6)
        torque_rows, _ = _random_feasible_rows(rng)
        acc_rows = ConstraintRows(torque_rows.A @ m, torque_rows.b - torque_rows.A @ offset, "acceleration")
        mapped = ConstraintRows(acc_rows.A @ minv, acc_rows.b + acc_rows.A @ minv @ offset, "torque")
        ddq, status = solve(qp_module.objective_qp(objective, acc_rows, m, offset, metric, end_point_weight(EPS)),
                            cfg)
        assert status is QPStatus.SOLVED
        tau, status = solve(qp_module.objective_qp(objective, mapped, metric=metric,
                                                   metric_weight=end_point_weight(EPS)), cfg)
        assert status is QPStatus.SOLVED
        np.testing.assert_allclose(m @ ddq + offset, tau, rtol=0, atol=ACC_TOL["daqp"])


def test_inertia_metric_keeps_the_minimiser_of_any_task_hessian_and_weighs_the_end_point_term_alone(rng):
    """The minimiser is the unweighed QP's bit for bit also for a Hessian that is not exactly symmetric (both
    solve with its symmetric part), and a float Hessian with float task terms besides the end-point term's
    (h + 1) is weighed as its matrix: only h I gets the metric."""
    h, metric = end_point_weight(EPS), qp_module.inertia_metric(np.diag(rng.uniform(0.5, 5.0, 6)))
    far = ConstraintRows.empty(6, "torque")
    for _ in range(5):
        hessian, c = _task_objective(rng)
        hessian = hessian + 1e-3 * rng.normal(size=(6, 6))  # a product such as (J^T K) J, symmetric to rounding
        weighed = qp_module.objective_qp((hessian, c), far, metric=metric, metric_weight=h)
        plain = qp_module.objective_qp((hessian, c), far)
        assert weighed.unconstrained_minimizer().tobytes() == plain.unconstrained_minimizer().tobytes()
        floats = qp_module.objective_qp((h + 1.0, c), far, metric=metric, metric_weight=h)
        matrix = qp_module.objective_qp(((h + 1.0) * np.eye(6), c), far, metric=metric, metric_weight=h)
        np.testing.assert_array_equal(floats.H, matrix.H)
        np.testing.assert_array_equal(floats.f, matrix.f)
        np.testing.assert_allclose(floats.H, (h + 1.0) * np.eye(6) + h * (metric - np.eye(6)), rtol=0,
                                   atol=HESSIAN_TOL)


def test_inertia_metric_on_a_matrix_hessian_needs_the_weight_it_replaces(rng):
    """A matrix Hessian does not say which h I term the metric replaces: without metric_weight it is refused."""
    with pytest.raises(ValueError, match="metric_weight"):
        qp_module.objective_qp(_task_objective(rng), ConstraintRows.empty(6, "torque"), metric=np.eye(6))


@pytest.mark.parametrize("name", SOLVERS)
def test_inertia_metric_with_the_box_is_the_hard_qp_whenever_the_rows_can_hold(robot, data, rng, random_state,
                                                                            name):
    """solve_within under W: where the rows can hold with the torque limits, its torque is the minimiser of the
    weighed QP with the rows and the box as hard rows (no softening), and without binding rows it is the closed
    form tau*/(1 + eps) bit for bit (the weighed QP keeps its minimiser when the box joins its rows)."""
    cfg = SolverConfig(name=name)
    solver = QPSolver(cfg)
    for _ in range(20):
        state = compute_state(robot, data, *random_state())
        metric = qp_module.inertia_metric(state.mass_matrix_inv)
        rows, _ = _random_feasible_rows(rng, scale=30.0)
        tau_star = rng.normal(0.0, 150.0, 6)
        objective = end_point_objective(tau_star, EPS)
        x, status = solver.solve_within(qp_module.objective_qp(objective, rows, metric=metric), _box(), 1e5)
        hard, hard_status = solve(qp_module.objective_qp(objective, rows.stack(_box()), metric=metric), cfg)
        assert status is QPStatus.SOLVED and hard_status is QPStatus.SOLVED
        np.testing.assert_allclose(x, hard, rtol=0, atol=SOLUTION_TOL[name])
        assert np.abs(x).max() <= 320.0 + ROW_TOL

        free = tau_star / (1 + EPS)
        far = ConstraintRows(rng.normal(size=(3, 6)), np.full(3, 1e9), "torque")
        x, status = solver.solve_within(qp_module.objective_qp(objective, far, metric=metric), _box(1e4), 1e5)
        assert status is QPStatus.SOLVED
        np.testing.assert_array_equal(x, free)


def test_rows_on_the_other_variable_are_refused_by_the_qp():
    """Rows on ddq in a torque QP (or on tau in an acceleration QP) are an error naming the formulation to use."""
    from safeqp_cli.qp import objective_qp
    from safeqp_cli.safety.rows import ConstraintRows

    on_acceleration = ConstraintRows(np.eye(2), np.ones(2), "acceleration")
    with pytest.raises(ValueError, match="rows on the acceleration in a QP on the torque.*formulation='torque'"):
        objective_qp((1.0, np.zeros(2)), on_acceleration)
    with pytest.raises(ValueError, match="rows on the torque in a QP on the acceleration"):
        objective_qp((1.0, np.zeros(2)), ConstraintRows(np.eye(2), np.ones(2), "torque"), np.eye(2), np.zeros(2))
