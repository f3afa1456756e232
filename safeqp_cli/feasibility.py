"""Why a step's safety rows could not all hold: each constraint's rows alone and together, within the torque limits.

At step k (sample k to k + 1) the QP asks for a torque tau with A_c tau <= b_c for the rows of every
safety constraint c and -tau_max <= tau <= tau_max. With ``constraints.torque_limit: qp`` a step whose
rows it softened (``qp_slack`` > 0) is one where no torque within the limits meets them all (with the
paper's clipping, ``qp_slack`` > 0 may also be a torque the clipping moved out of rows that could hold),
and the question is which constraints conflict. For a set of rows, each scaled to unit norm
(a_i / |a_i|, b_i / |a_i|, so that every row's violation is in N m), the linear program

    v* = min_(tau, v) v    s.t.  a_i^T tau / |a_i| - b_i / |a_i| <= v  for every row i,
                                 -tau_max <= tau <= tau_max

gives the least violation v* [N m]: v* <= 0, some torque within the limits holds every row with
|v*| to spare on each; v* > 0, none does, and the best misses some row by v*. It is taken for each
constraint's rows alone, for all rows but one constraint's, and for all of them. Rows at the pose
predicted for the end of the step are those of the torque the step applied (its last prediction
pass); another torque would predict another pose, so v* > 0 says that these rows, as built, could not
hold.

The rows are those the step's torque was solved under: the scenario is simulated again with each
constraint's ``compute`` recorded (``simulate_many(..., constraints=...)``), and a step's last call
is kept, since the prediction passes compute the rows again at the pose the torque leads to. The
rows are on the torque in every formulation (the constraints' own form, safety/registry.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from .config import Config
from .qp import unit_rows
from .robot import RobotModel, load_robot
from .safety.context import SafetyContext
from .safety.registry import SafetyConstraint, build_constraints
from .safety.rows import ConstraintRows
from .scenario import Scenario
from .simulation import simulate_many
from .trace import Trace

__all__ = ["StepFeasibility", "constraint_names", "least_violation", "scenario_feasibility", "step_rows"]


@dataclass(frozen=True)
class StepFeasibility:
    """The least violations of one step's rows [N m] (None: no rows in that set).

    Attributes:
        step: k, the step from sample k to sample k + 1.
        slack: qp_slack of the step in the rerun [N m] (> 0: its rows were softened).
        alone: {constraint: v* of its rows alone}.
        without: {constraint: v* of every other constraint's rows}.
        together: v* of every row.
    """

    step: int
    slack: float
    alone: dict[str, float | None]
    without: dict[str, float | None]
    together: float | None


def least_violation(rows: ConstraintRows, torque_limit: np.ndarray) -> float | None:
    """v* = min max_i (a_i^T tau - b_i) / |a_i| over |tau| <= tau_max [N m] (module docstring); None without rows.

    Rows are scaled and zero rows dropped as the QP does (``qp.unit_rows``: a = 0, or a bound no torque
    of an arm reaches): a zero row holds whatever tau, or, with b < 0, never (v* = inf).
    """
    if rows.variable != "torque":
        raise ValueError(f"rows on the {rows.variable}: the least violation is taken on the torque")
    a, b, feasible = unit_rows(rows)
    if not feasible:
        return float("inf")
    if not len(b):
        return None
    m, nv = a.shape
    result = linprog(np.r_[np.zeros(nv), 1.0], A_ub=np.c_[a, -np.ones(m)], b_ub=b,
                     bounds=[(-t, t) for t in torque_limit] + [(None, None)], method="highs")
    if result.status != 0:  # bounded and always feasible (v large enough), so only a solver failure lands here
        raise RuntimeError(f"the linear program of the least violation failed: {result.message}")
    return float(result.x[-1])


def constraint_names(config: Config) -> list[str]:
    """The ``type`` of each ``constraints.safety`` entry, a repeated one numbered (``impact_energy#2``)."""
    names: list[str] = []
    for entry in config.constraints.safety:
        count = sum(1 for n in names if n.split("#")[0] == entry.type)
        names.append(entry.type if count == 0 else f"{entry.type}#{count + 1}")
    return names


class _StepLog:
    """Each step's rows per constraint: a new SafetyContext is a new step; a later call for the same
    context (a prediction pass) replaces the rows of the earlier one."""

    def __init__(self, count: int):
        self.steps: list[list[ConstraintRows | None]] = []
        self.count = count
        self._context: SafetyContext | None = None

    def record(self, index: int, context: SafetyContext, rows: ConstraintRows) -> None:
        if context is not self._context:
            self._context = context
            self.steps.append([None] * self.count)
        self.steps[-1][index] = rows


class _Recorded:
    """A constraint that hands its rows of each call to a ``_StepLog``; everything else is the constraint's."""

    def __init__(self, constraint: SafetyConstraint, index: int, log: _StepLog):
        self._constraint, self._index, self._log = constraint, index, log
        self.fields, self.predicts = constraint.fields, constraint.predicts

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]:
        rows, diagnostics = self._constraint.compute(context)
        self._log.record(self._index, context, rows)
        return rows, diagnostics


def step_rows(config: Config, scenario: Scenario, robot: RobotModel | None = None
              ) -> tuple[Trace, list[dict[str, ConstraintRows]]]:
    """Simulate ``scenario`` with the constraints and keep, for each step k, the rows of each constraint
    its torque was solved under ({name: rows}, names of ``constraint_names``).

    The recording leaves the trace bit for bit that of ``simulate_many(config, [scenario], True)``. A
    scenario without obstacles has no rows (an empty list).
    """
    robot = robot or load_robot(config.robot)
    built = build_constraints(config)
    log = _StepLog(len(built))
    recorded = tuple(_Recorded(c, i, log) for i, c in enumerate(built))
    (trace,) = simulate_many(config, [scenario], True, robot, constraints=recorded)
    names = constraint_names(config)
    return trace, [dict(zip(names, step)) for step in log.steps]


def scenario_feasibility(config: Config, scenario: Scenario, steps: list[int] | None = None,
                         robot: RobotModel | None = None, limit: int | None = None
                         ) -> tuple[Trace, list[StepFeasibility]]:
    """The least violations at ``steps`` (default: the steps with qp_slack > 0, the first ``limit`` of them if
    given) of ``scenario`` under ``config``.

    Raises:
        ValueError: a step the rerun did not simulate, or a scenario without obstacles (no rows).
    """
    if not len(scenario.obstacles):
        raise ValueError("the scenario has no obstacle, so its steps have no safety rows")
    samples = config.simulation.samples
    for k in steps or ():
        if not 0 <= k < samples:
            raise ValueError(f"step {k}: the scenario's steps are 0-{samples - 1}")
    robot = robot or load_robot(config.robot)
    trace, per_step = step_rows(config, scenario, robot)
    slack = trace.arrays["qp_slack"]
    asked = [k for k in range(len(per_step)) if slack[k] > 0][:limit] if steps is None else steps
    for k in asked:
        if k >= len(per_step):
            raise ValueError(f"step {k}: the simulation stopped after step {len(per_step) - 1} ({trace.message})")
    tau_max = robot.torque_limit

    def of(rows: dict[str, ConstraintRows], names: list[str]) -> float | None:
        return least_violation(ConstraintRows.stacked([rows[n] for n in names], robot.nv), tau_max)

    result = []
    for k in asked:
        rows = per_step[k]
        alone = {n: of(rows, [n]) for n in rows}
        without = {n: of(rows, [m for m in rows if m != n]) for n in rows} if len(rows) > 1 else {}
        result.append(StepFeasibility(k, float(slack[k]), alone, without, of(rows, list(rows))))
    return trace, result
