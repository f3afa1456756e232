"""The QP of each control step (paper eq. 47-52) and its solvers.

    min_x  1/2 x^T H x + f^T x    s.t.  A x <= b

Torque form: x = tau, ||tau* - tau||^2 + eps ||tau||^2 gives H = 2 (1 + eps) I,
f = -2 tau*. Acceleration form: x = ddq and the same objective on the torque it
implies, tau = M ddq + c with c = gamma - tau_e, gives H = 2 (1 + eps) M M,
f = 2 M ((1 + eps) c - tau*). With no rows the minimiser is closed form
(tau*/(1 + eps) exactly in the torque form); no solver is called, and none either
when that minimiser already satisfies every row.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .config import SolverConfig
from .safety.rows import ConstraintRows


class QPStatus(IntEnum):
    """Outcome of one QP, stored per sample as ``qp_status``."""

    SOLVED = 0  #: solved by the solver, or closed form without rows
    ALMOST_SOLVED = 1  #: solved to reduced accuracy; solution used
    INFEASIBLE = 2  #: primal infeasible: rows contradict each other; fallback torque used
    MAX_ITERATIONS = 3  #: iteration or time cap reached; fallback torque used
    NUMERICAL_ERROR = 4  #: numerical error or insufficient progress; fallback torque used
    SOLVER_ERROR = 5  #: the solver raised; fallback torque used
    NO_QP = -1  #: sample not simulated (after a divergence)

    @property
    def usable(self) -> bool:
        """Whether the solution may be applied."""
        return self in (QPStatus.SOLVED, QPStatus.ALMOST_SOLVED)


@dataclass(frozen=True)
class QuadraticProgram:
    """min 1/2 x^T H x + f^T x s.t. rows; ``identity_scale`` = h when H = h I (torque form)."""

    H: np.ndarray
    f: np.ndarray
    rows: ConstraintRows
    identity_scale: float | None = None

    def unconstrained_minimizer(self) -> np.ndarray:
        """-H^-1 f."""
        if self.identity_scale is not None:
            return -self.f / self.identity_scale
        return np.linalg.solve(self.H, -self.f)


def torque_qp(tau_star: np.ndarray, regularization: float, rows: ConstraintRows) -> QuadraticProgram:
    """QP in the torque: x = tau [N m]."""
    scale = 2.0 * (1.0 + regularization)
    nv = len(tau_star)
    return QuadraticProgram(scale * np.eye(nv), -2.0 * tau_star, rows, identity_scale=scale)


def acceleration_qp(
    tau_star: np.ndarray, regularization: float, mass_matrix: np.ndarray, torque_offset: np.ndarray, rows: ConstraintRows
) -> QuadraticProgram:
    """QP in the joint acceleration: x = ddq [rad/s^2], tau = M ddq + torque_offset."""
    scale = 1.0 + regularization
    hessian = 2.0 * scale * mass_matrix @ mass_matrix
    return QuadraticProgram(0.5 * (hessian + hessian.T), 2.0 * mass_matrix @ (scale * torque_offset - tau_star), rows)


def _normalized(rows: ConstraintRows) -> tuple[np.ndarray, np.ndarray, bool]:
    """Rows scaled to unit norm (same feasible set, better conditioning); drop 0 <= b rows.

    Returns (A, b, feasible); feasible is False when a zero row has b < 0.
    """
    norms = np.linalg.norm(rows.A, axis=1)
    zero = norms == 0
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


def _dense_csc(matrix: np.ndarray, upper: bool):
    """scipy CSC of a small dense matrix, built from its arrays (no format conversion)."""
    from scipy.sparse import csc_matrix

    m, n = matrix.shape
    if upper:
        rows = [np.arange(j + 1) for j in range(n)]
        data = np.concatenate([matrix[: j + 1, j] for j in range(n)])
        indices = np.concatenate(rows)
        indptr = np.concatenate([[0], np.cumsum([j + 1 for j in range(n)])])
    else:
        data = matrix.T.ravel()
        indices = np.tile(np.arange(m), n)
        indptr = np.arange(0, m * n + 1, m)
    return csc_matrix((data, indices, indptr), shape=(m, n))


def _solve_clarabel(qp: QuadraticProgram, a: np.ndarray, b: np.ndarray, cfg: SolverConfig):
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = cfg.max_iter
    settings.tol_feas = cfg.tolerance
    settings.tol_gap_abs = cfg.tolerance
    settings.tol_gap_rel = cfg.tolerance
    solver = clarabel.DefaultSolver(
        _dense_csc(qp.H, upper=True), qp.f, _dense_csc(a, upper=False), b, [clarabel.NonnegativeConeT(len(b))], settings
    )
    sol = solver.solve()
    status = _CLARABEL_STATUS.get(str(sol.status), QPStatus.NUMERICAL_ERROR)
    return np.array(sol.x), status


def _solve_daqp(qp: QuadraticProgram, a: np.ndarray, b: np.ndarray, cfg: SolverConfig):
    import daqp

    lower = np.full(len(b), -1e30)
    sense = np.zeros(len(b), dtype=np.int32)
    x, _, exitflag, _ = daqp.solve(
        np.ascontiguousarray(qp.H), np.ascontiguousarray(qp.f), np.ascontiguousarray(a), b, lower, sense
    )
    if exitflag >= 1:
        return np.asarray(x), QPStatus.SOLVED
    if exitflag == -1:
        return np.asarray(x), QPStatus.INFEASIBLE
    if exitflag == -4:
        return np.asarray(x), QPStatus.MAX_ITERATIONS
    return np.asarray(x), QPStatus.NUMERICAL_ERROR


_SOLVERS = {"clarabel": _solve_clarabel, "daqp": _solve_daqp}


def solve(qp: QuadraticProgram, cfg: SolverConfig) -> tuple[np.ndarray, QPStatus]:
    """Minimiser of ``qp`` and its status; the closed form when there are no rows.

    A solver exception (Clarabel's PanicException derives from BaseException) is
    reported as ``SOLVER_ERROR`` with a NaN solution, never raised.
    """
    unconstrained = qp.unconstrained_minimizer()
    # The unconstrained minimiser, when it satisfies every row, is the exact optimum; an
    # iterative solver would only add its tolerance, which the paper's explicit step can
    # amplify where dt B lambda_max(M^-1) > 2.
    if qp.rows.count == 0 or np.all(qp.rows.A @ unconstrained <= qp.rows.b):
        return unconstrained, QPStatus.SOLVED
    a, b, feasible = _normalized(qp.rows)
    if not feasible:
        return np.full(len(qp.f), np.nan), QPStatus.INFEASIBLE
    if len(b) == 0:
        return unconstrained, QPStatus.SOLVED
    try:
        x, status = _SOLVERS[cfg.name](qp, a, b, cfg)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException:  # noqa: BLE001 - solver panics must not end a batch
        return np.full(len(qp.f), np.nan), QPStatus.SOLVER_ERROR
    if status.usable and not np.all(np.isfinite(x)):
        status = QPStatus.NUMERICAL_ERROR
    return x, status
