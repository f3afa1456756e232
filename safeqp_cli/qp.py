"""The QP of each control step (paper eq. 47-52) and its solvers.

    min_x  1/2 x^T H x + f^T x    s.t.  A x <= b

The objective is the sum of the controller's task terms on the torque, 1/2 tau^T H_t tau + c_t^T tau
(``task_objective``, tasks.py); the paper's single end-point task ||tau* - tau||^2 + eps ||tau||^2
gives H_t = 2 (1 + eps) I, c_t = -2 tau*. Torque form: x = tau, H = H_t, f = c_t. Acceleration
form: x = ddq and the same objective on the torque it implies, tau = M ddq + o with
o = gamma - tau_e: H = M H_t M, f = M (H_t o + c_t), for the paper's H = 2 (1 + eps) M M,
f = 2 M ((1 + eps) o - tau*). With no rows the minimiser is closed form (-H^-1 f, a linear
solve; tau*/(1 + eps) exactly for the paper's torque form); no solver is called, and none either
when that minimiser already satisfies every row.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .config import SolverConfig
from .safety.rows import ConstraintRows
from .tasks import Objective, end_point_objective
from .trace import QPStatus

__all__ = [
    "QPSolver", "QPStatus", "QuadraticProgram", "acceleration_qp", "inertia_metric", "objective_qp",
    "safety_inequalities", "softened", "solve", "task_objective", "torque_qp", "unit_rows",
]


@dataclass(frozen=True)
class QuadraticProgram:
    """min 1/2 x^T H x + f^T x s.t. rows; ``identity_scale`` = h when H = h I (torque form); ``minimizer``,
    when known in closed form, -H^-1 f itself (what ``unconstrained_minimizer`` returns, bit for bit)."""

    hessian: np.ndarray | None
    f: np.ndarray
    rows: ConstraintRows
    identity_scale: float | None = None
    minimizer: np.ndarray | None = None

    @property
    def H(self) -> np.ndarray:
        """The Hessian (built on demand for the torque form: most steps never need it)."""
        if self.hessian is None:
            return self.identity_scale * np.eye(len(self.f))
        return self.hessian

    def unconstrained_minimizer(self) -> np.ndarray:
        """-H^-1 f."""
        if self.minimizer is not None:
            return self.minimizer
        if self.identity_scale is not None:
            return -self.f / self.identity_scale
        return np.linalg.solve(self.H, -self.f)


def inertia_metric(mass_matrix_inv: np.ndarray) -> np.ndarray:
    """W = n M^-1 / tr(M^-1) [-]: the torque metric of ``constraints.correction_metric: inertia``.

    Nearest in |dtau|_W, proportional to sqrt(dtau^T M^-1 dtau) = |M^-1/2 dtau|, is the least change of
    the acceleration Delta ddq = M^-1 dtau in the kinetic-energy metric, Delta ddq^T M Delta ddq (in the sense
    of Gauss's principle of least constraint). For one binding row a^T tau <= b the correction is
    dtau = -mu W^-1 a; for an energy row a = dt M^-1 J_p^T, so dtau is along J_p^T and Delta ddq along
    M^-1 J_p^T, the dynamically consistent direction, where the torque norm gives dtau along M^-1 J_p^T
    and Delta ddq along M^-2 J_p^T, which loads the joints of small inertia (docs/method.md). The scale
    (mean eigenvalue 1) leaves every minimiser as it is and keeps the objective's multipliers of the order
    of the torque norm's, which the slack penalty of a softened QP must exceed.
    """
    return mass_matrix_inv * (len(mass_matrix_inv) / np.trace(mass_matrix_inv))


def objective_qp(
    objective: Objective, rows: ConstraintRows, mass_matrix: np.ndarray | None = None,
    torque_offset: np.ndarray | None = None, metric: np.ndarray | None = None,
    metric_weight: float | None = None,
) -> QuadraticProgram:
    """The QP of an objective (H, c) on the torque (``task_objective``) and ``rows`` in the QP's variable.

    Without ``mass_matrix`` the torque form, x = tau [N m]; with it the acceleration form, x = ddq
    [rad/s^2] with tau = M ddq + torque_offset: H_x = M H M, f = M (H o + c). H as a float h (h I,
    the paper's objective) keeps the torque form on its closed form, and the acceleration form on the
    arithmetic it has always had: 2 s M M and 2 M (s o - tau*) with s = h/2 = 1 + eps.

    ``metric`` W (``inertia_metric``) replaces the identity of the objective's h I term (the end-point
    task's, h = ``metric_weight``; by default a float H, which is then that term alone) around the same
    minimiser tau_0 = -H^-1 c: H_W = H + h (W - I), c_W = -H_W tau_0, which is (h W, W c) for H = h I.
    tau_0, the torque the QP returns when no row binds, is the unweighed objective's, bit for bit (given
    to the torque form's QP in closed form); when rows bind, the end-point task's share of the correction
    is measured in the W norm and the added tasks' terms keep theirs (H - h I is their sum, positive
    semidefinite, so H_W is definite).
    """
    wanted = "torque" if mass_matrix is None else "acceleration"
    if rows.variable != wanted:
        raise ValueError(f"rows on the {rows.variable} in a QP on the {wanted}: build them with formulation={wanted!r}")
    hessian, c = objective
    scalar = not isinstance(hessian, np.ndarray)
    if metric is not None:
        if scalar and metric_weight not in (None, hessian):
            hessian, scalar = hessian * np.eye(len(c)), False  # float task terms besides the end-point term's
        if scalar:
            minimizer = -c / hessian
            # Symmetrised as every matrix Hessian here: Clarabel reads the upper triangle, DAQP the whole.
            hessian, c = 0.5 * hessian * (metric + metric.T), metric @ c
        else:
            if metric_weight is None:
                raise ValueError("a torque metric on a matrix Hessian needs metric_weight, the scale h of the "
                                 "h I term it replaces (tasks.end_point_weight)")
            hessian = 0.5 * (hessian + hessian.T)
            minimizer = np.linalg.solve(hessian, -c)  # as the unweighed QP's unconstrained_minimizer solves it
            hessian = hessian + metric_weight * (0.5 * (metric + metric.T) - np.eye(len(c)))
            c = -hessian @ minimizer
        if mass_matrix is None:
            return QuadraticProgram(hessian, c, rows, minimizer=minimizer)
        scalar = False
    if mass_matrix is None:
        if scalar:
            return QuadraticProgram(None, c, rows, identity_scale=hessian)
        return QuadraticProgram(0.5 * (hessian + hessian.T), c, rows)
    if scalar:
        scale = 0.5 * hessian
        hessian = 2.0 * scale * mass_matrix @ mass_matrix
        f = 2.0 * mass_matrix @ (scale * torque_offset + 0.5 * c)
    else:
        f = mass_matrix @ (hessian @ torque_offset + c)
        hessian = mass_matrix @ hessian @ mass_matrix
    return QuadraticProgram(0.5 * (hessian + hessian.T), f, rows)


def torque_qp(tau_star: np.ndarray, regularization: float, rows: ConstraintRows) -> QuadraticProgram:
    """The paper's QP (the end-point task alone) in the torque: x = tau [N m]."""
    return objective_qp(end_point_objective(tau_star, regularization), rows)


def acceleration_qp(
    tau_star: np.ndarray, regularization: float, mass_matrix: np.ndarray, torque_offset: np.ndarray,
    rows: ConstraintRows,
) -> QuadraticProgram:
    """The paper's QP in the joint acceleration: x = ddq [rad/s^2], tau = M ddq + torque_offset."""
    return objective_qp(end_point_objective(tau_star, regularization), rows, mass_matrix, torque_offset)


def task_objective(tasks, context) -> Objective:
    """Every task's term at ``context`` summed in order: (sum H_i, sum c_i) on the torque.

    ``tasks`` are ``tasks.Task`` objects (the end-point task first), ``context`` their
    ``tasks.TaskContext``. Hessians given as floats (multiples of I) stay a float while no matrix
    joins them; the sum starts from the first term, so that the paper's task alone is its own term.
    """
    hessian, c = tasks[0].compute_qp_objective(context)
    for task in tasks[1:]:
        term_hessian, term_c = task.compute_qp_objective(context)
        if isinstance(hessian, np.ndarray) or isinstance(term_hessian, np.ndarray):
            hessian = _as_matrix(hessian, len(c)) + _as_matrix(term_hessian, len(c))
        else:
            hessian = hessian + term_hessian
        c = c + term_c
    return hessian, c


def _as_matrix(hessian: float | np.ndarray, n: int) -> np.ndarray:
    return hessian if isinstance(hessian, np.ndarray) else hessian * np.eye(n)


def safety_inequalities(
    constraints, context, formulation: str
) -> tuple[ConstraintRows, ConstraintRows, dict[str, object]]:
    """Every constraint's rows at ``context`` stacked in order, in the QP's variable and on the torque.

    ``constraints`` are ``safety.SafetyConstraint`` objects, ``context`` their ``safety.SafetyContext``.
    Returns (rows in ``formulation``'s variable, the same rows on the torque, the constraints'
    diagnostics by field name).
    """
    computed = [constraint.compute(context) for constraint in constraints]
    rows = ConstraintRows.stacked((found for found, _ in computed), len(context.state.dq))
    diagnostics: dict[str, object] = {}
    for _, values in computed:
        diagnostics.update(values)
    return context.in_formulation(rows, formulation), rows, diagnostics


#: A row a x <= b whose bound |b| / |a| exceeds this binds only at |x| beyond it [N m, or rad/s^2 in the
#: acceleration form], which no torque or acceleration of an arm reaches: it is treated as the zero row it
#: is up to round-off (a force map u^T pinv(J_c^T) of ~1e-16 beside F_safe = 150 N would otherwise scale to
#: a bound of ~1e18 that the solver cannot represent).
VACUOUS_BOUND = 1e9


def unit_rows(rows: ConstraintRows) -> tuple[np.ndarray, np.ndarray, bool]:
    """Rows scaled to unit norm (same feasible set, better conditioning); zero rows dropped.

    A row is zero when a = 0 or |b| > VACUOUS_BOUND |a|. Returns (A, b, feasible); feasible is False
    when a zero row has b < 0 (0 <= b fails whatever x).
    """
    norms = np.linalg.norm(rows.A, axis=1)
    zero = (norms == 0) | (np.abs(rows.b) > VACUOUS_BOUND * norms)
    feasible = bool(np.all(rows.b[zero] >= 0))
    keep = ~zero
    return rows.A[keep] / norms[keep, None], rows.b[keep] / norms[keep], feasible


_CLARABEL_STATUS = {
    "Solved": QPStatus.SOLVED,
    "AlmostSolved": QPStatus.ALMOST_SOLVED,
    "PrimalInfeasible": QPStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": QPStatus.INFEASIBLE,
    "DualInfeasible": QPStatus.NUMERICAL_ERROR,
    "AlmostDualInfeasible": QPStatus.NUMERICAL_ERROR,
    "MaxIterations": QPStatus.MAX_ITERATIONS,
    "MaxTime": QPStatus.MAX_ITERATIONS,
    "NumericalError": QPStatus.NUMERICAL_ERROR,
    "InsufficientProgress": QPStatus.NUMERICAL_ERROR,
}


def _upper_pattern(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSC row indices, indptr and column of each entry of the dense upper triangle of (n, n)."""
    rows = np.concatenate([np.arange(j + 1) for j in range(n)])
    cols = np.repeat(np.arange(n), np.arange(1, n + 1))
    indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
    return rows, indptr, cols


class _ClarabelWorkspace:
    """Clarabel solvers of one simulation, one per row count, updated in place.

    Dense CSC arrays are built directly (no scipy conversion per step) and a solver
    whose problem has the same shape is updated rather than set up again.
    """

    def __init__(self, cfg: SolverConfig):
        import clarabel

        self._clarabel = clarabel
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.max_iter = cfg.max_iter
        self.settings.tol_feas = cfg.tolerance
        self.settings.tol_gap_abs = cfg.tolerance
        self.settings.tol_gap_rel = cfg.tolerance
        self.solvers: dict[tuple[int, int], object] = {}
        self._pattern: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def solve(self, qp: QuadraticProgram, a: np.ndarray, b: np.ndarray):
        from scipy.sparse import csc_matrix

        m, n = a.shape
        if self._pattern is None or len(self._pattern[1]) != n + 1:
            self._pattern = _upper_pattern(n)
        p_rows, p_indptr, p_cols = self._pattern
        p_data = qp.H[p_rows, p_cols]
        a_data = a.T.ravel()
        solver = self.solvers.get((m, n))
        if solver is None:
            clarabel = self._clarabel
            p_mat = csc_matrix((p_data, p_rows, p_indptr), shape=(n, n))
            a_mat = csc_matrix((a_data, np.tile(np.arange(m), n), np.arange(0, m * n + 1, m)), shape=(m, n))
            solver = clarabel.DefaultSolver(p_mat, qp.f, a_mat, b, [clarabel.NonnegativeConeT(m)], self.settings)
            self.solvers[(m, n)] = solver
        else:
            solver.update(P=p_data, q=qp.f, A=a_data, b=b)
        sol = solver.solve()
        return np.array(sol.x), _CLARABEL_STATUS.get(str(sol.status), QPStatus.NUMERICAL_ERROR)


class _DaqpWorkspace:
    """DAQP, a dual active-set solver for small dense QPs.

    ``SolverConfig`` maps onto DAQP's keyword settings of ``daqp.solve``:

    * ``max_iter`` -> ``iter_limit``: DAQP's cap on active-set iterations (each adds a row to
      or removes one from the working set); reaching it is exit flag -4, ``MAX_ITERATIONS``.
    * ``tolerance`` -> ``primal_tol``, DAQP's primal feasibility tolerance: the row violation it
      accepts when it stops. A dual active-set method keeps its iterates dual feasible and stops
      once the primal iterate satisfies every row to ``primal_tol``, so this is the setting
      that plays the role of Clarabel's ``tol_feas`` (DAQP has no duality gap to bound).
      ``dual_tol`` (the multipliers' sign test) keeps DAQP's default.

    DAQP's own defaults (``iter_limit`` 10000, ``primal_tol`` 1e-6) are thus replaced by the
    config's (200 and 1e-8 by default).
    """

    def __init__(self, cfg: SolverConfig):
        import daqp

        self._daqp = daqp
        self.cfg = cfg
        self.settings = {"iter_limit": cfg.max_iter, "primal_tol": cfg.tolerance}

    def solve(self, qp: QuadraticProgram, a: np.ndarray, b: np.ndarray):
        lower = np.full(len(b), -1e30)
        sense = np.zeros(len(b), dtype=np.int32)
        x, _, exitflag, _ = self._daqp.solve(
            np.ascontiguousarray(qp.H), np.ascontiguousarray(qp.f), np.ascontiguousarray(a), b, lower, sense,
            **self.settings,
        )
        x = np.asarray(x)
        if exitflag >= 1:
            return x, QPStatus.SOLVED
        if exitflag == -1:
            return x, QPStatus.INFEASIBLE
        if exitflag == -4:
            return x, QPStatus.MAX_ITERATIONS
        return x, QPStatus.NUMERICAL_ERROR


_WORKSPACES = {"clarabel": _ClarabelWorkspace, "daqp": _DaqpWorkspace}


class QPSolver:
    """Solves the QPs of one simulation with the configured solver.

    Keeps the solver's workspace between steps; create one per simulation so
    that each scenario's results depend on that scenario alone.
    """

    def __init__(self, cfg: SolverConfig):
        self.cfg = cfg
        self._workspace = _WORKSPACES[cfg.name](cfg)

    def solve_torque(self, tau_star: np.ndarray, regularization: float, rows: ConstraintRows):
        """``solve(torque_qp(tau_star, regularization, rows))``, without building the QP when there
        are no rows: tau*/(1 + eps), bitwise the closed form of ``solve``."""
        if rows.count == 0:
            return tau_star / (1.0 + regularization), QPStatus.SOLVED
        return self.solve(torque_qp(tau_star, regularization, rows))

    def solve_within(self, qp: QuadraticProgram, hard: ConstraintRows, penalty: float) -> tuple[np.ndarray, QPStatus]:
        """Minimiser of ``qp`` with the ``hard`` rows (the torque limits) added.

        When its rows and the hard rows cannot all hold, the rows of ``qp`` are softened
        (``softened``) and the minimiser of that QP is returned: the rows then hold as
        nearly as the hard rows allow.
        """
        x, status = self.solve(dataclasses.replace(qp, rows=qp.rows.stack(hard)))
        if status.usable or qp.rows.count == 0:
            return x, status
        x, status = self.solve(softened(qp, hard, penalty))
        return x[: len(qp.f)], status

    def solve(self, qp: QuadraticProgram) -> tuple[np.ndarray, QPStatus]:
        """Minimiser of ``qp`` and its status; the closed form when no row binds it.

        A solver exception (Clarabel's PanicException derives from BaseException) is
        reported as ``SOLVER_ERROR`` with a NaN solution, never raised.
        """
        unconstrained = qp.unconstrained_minimizer()
        # The unconstrained minimiser, when it satisfies every row, is the exact optimum; an
        # iterative solver would only add its tolerance, which the paper's explicit step can
        # amplify where dt B lambda_max(M^-1) > 2.
        if qp.rows.count == 0 or np.all(qp.rows.A @ unconstrained <= qp.rows.b):
            return unconstrained, QPStatus.SOLVED
        # Rows remain: a zero row with b >= 0 holds at any x, so it cannot have stopped the return above.
        a, b, feasible = unit_rows(qp.rows)
        if not feasible:
            return np.full(len(qp.f), np.nan), QPStatus.INFEASIBLE
        try:
            x, status = self._workspace.solve(qp, a, b)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException:  # noqa: BLE001 - solver panics must not end a batch
            return np.full(len(qp.f), np.nan), QPStatus.SOLVER_ERROR
        if status.usable and not np.all(np.isfinite(x)):
            status = QPStatus.NUMERICAL_ERROR
        if status.usable:
            x = _polish(qp, a, b, x)
        return x, status


#: A unit-norm row whose slack is below this times (1 + max |x|) is a candidate active row for
#: polishing; a wrong candidate shows as a negative multiplier and the polish is not used.
ACTIVE_SLACK = 1e-5


def _polish(qp: QuadraticProgram, a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Exact optimum on the active set of an interior-point solution, when it checks out.

    Solves the KKT system of min 1/2 x^T H x + f^T x s.t. the active rows hold with
    equality; kept only if its multipliers are >= 0 and it satisfies every row, i.e.
    it is the true optimum. Otherwise the solver's solution stands.
    """
    active = (b - a @ x) <= ACTIVE_SLACK * (1.0 + np.abs(x).max())
    if not active.any():
        return x
    a_act, b_act = a[active], b[active]
    n, m = len(x), len(b_act)
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n] = qp.H
    kkt[:n, n:] = a_act.T
    kkt[n:, :n] = a_act
    try:
        sol = np.linalg.solve(kkt, np.concatenate([-qp.f, b_act]))
    except np.linalg.LinAlgError:
        return x
    polished, multipliers = sol[:n], sol[n:]
    scale = 1.0 + np.abs(b).max()
    if np.all(multipliers >= 0) and np.all(a @ polished - b <= 1e-12 * scale):
        return polished
    return x


#: Curvature [1/(N m)^2 per unit of objective] of the slack variables: keeps the slack QP strictly
#: convex (DAQP needs a positive definite Hessian) while the linear penalty decides the slack.
SLACK_CURVATURE = 1e-6


def softened(qp: QuadraticProgram, hard: ConstraintRows, penalty: float) -> QuadraticProgram:
    """``qp`` with each of its rows, scaled to unit norm, relaxed by a slack s_i >= 0 costing ``penalty`` s_i.

    Variables (x, s): min 1/2 x^T H x + f^T x + penalty sum s + SLACK_CURVATURE/2 |s|^2 s.t.
    A_i x / |A_i| - s_i <= b_i / |A_i|, s >= 0 and the ``hard`` rows. Always feasible when the hard rows
    are; with a penalty above every multiplier of the rows, s = 0 whenever the rows can hold (exact penalty).
    """
    a, b, _ = unit_rows(qp.rows)
    n, m = len(qp.f), len(b)
    hessian = np.zeros((n + m, n + m))
    hessian[:n, :n] = qp.H
    hessian[n:, n:] = SLACK_CURVATURE * np.eye(m)
    eye = np.eye(m)
    rows_a = np.block([[a, -eye], [np.zeros((m, n)), -eye], [hard.A, np.zeros((hard.count, m))]])
    rows_b = np.concatenate([b, np.zeros(m), hard.b])
    f = np.concatenate([qp.f, np.full(m, float(penalty))])
    return QuadraticProgram(hessian, f, ConstraintRows(rows_a, rows_b, qp.rows.variable))


def solve(qp: QuadraticProgram, cfg: SolverConfig) -> tuple[np.ndarray, QPStatus]:
    """Solve one QP with a fresh solver (see ``QPSolver.solve``)."""
    return QPSolver(cfg).solve(qp)
