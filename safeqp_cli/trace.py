"""The record of one simulated scenario: one array per quantity, one row per sample.

``TRACE_FIELDS`` lists the quantities every trace records, with their units and shapes;
each safety constraint declares the further fields it records (``SafetyConstraint.fields``),
and a trace carries the specs of all its fields, so the result store and the analysis
take names, units and shapes from the trace itself. Shapes use S samples, n joints,
K obstacles, L links.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np


class QPStatus(IntEnum):
    """Outcome of one QP, stored per sample as ``qp_status``."""

    SOLVED = 0  #: solved by the solver, or the closed form (no rows, or none binding)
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
class FieldSpec:
    """One recorded quantity."""

    name: str
    unit: str
    shape: str
    description: str
    dtype: str = "float64"

    def blank(self, shape: tuple[int, ...]) -> np.ndarray:
        """The not-yet-recorded value: zeros for integer fields (-1 for ``qp_status``), NaN otherwise."""
        if self.dtype == "float64":
            return np.full(shape, np.nan)
        return np.full(shape, -1 if self.name == "qp_status" else 0, dtype=self.dtype)


TRACE_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("t", "s", "(S,)", "time t = k dt"),
    FieldSpec("q", "rad", "(S, n)", "joint positions"),
    FieldSpec("dq", "rad/s", "(S, n)", "joint velocities"),
    FieldSpec("ddq", "rad/s^2", "(S, n)", "joint accelerations applied over the step k -> k+1"),
    FieldSpec("tau_des", "N m", "(S, n)", "tau*: controller torque clipped to the torque limit (QP target)"),
    FieldSpec("tau_qp", "N m", "(S, n)", "QP solution before the torque limit (fallback torque when the QP failed)"),
    FieldSpec("tau", "N m", "(S, n)", "applied actuator torque: tau_qp clipped to the torque limit"),
    FieldSpec("tau_contact", "N m", "(S, n)", "tau_e: joint torque of the human's contact forces"),
    FieldSpec("ee", "m", "(S, 3)", "end-effector position in world"),
    FieldSpec("goal_error", "m", "(S,)", "distance from the end-effector to the goal"),
    FieldSpec("goal_velocity", "m/s", "(S,)", "end-effector velocity toward the goal"),
    FieldSpec("approach_energy", "J", "(S, K)", "E_imp of the approaching point; NaN without one"),
    FieldSpec("approach_energy_limit", "J", "(S, K)", "E_lim(d) at the approaching point"),
    FieldSpec("approach_distance", "m", "(S, K)", "distance from the approaching point to the obstacle"),
    FieldSpec("approach_velocity", "m/s", "(S, K)", "speed of the approaching point toward the obstacle"),
    FieldSpec("approach_mass", "kg", "(S, K)", "effective mass m_ap toward the obstacle"),
    FieldSpec("approach_jacobian_norm", "m/rad", "(S, K)", "norm of J_ap = u^T J_a,v, the point Jacobian projected "
              "on the direction to the obstacle"),
    FieldSpec("approach_link", "1", "(S, K)", "link of the approaching point, 1-based"),
    FieldSpec("approach_s", "1", "(S, K)", "position s in [0, 1] of the approaching point on its link"),
    FieldSpec(
        "contact_force", "N", "(S, K, L)",
        "u_cphi^T pinv(J_c^T) tau_(k-1): force toward the human, checked against F_safe; NaN without contact",
    ),
    FieldSpec("contact_distance", "m", "(S, K, L)", "distance from the contact point to the obstacle; "
              "NaN without contact"),
    FieldSpec("contact_degenerate", "1", "(S, K, L)", "1 where the contact Jacobian norm is below the degenerate "
              "threshold", "uint8"),
    FieldSpec("qp_status", "1", "(S,)", "QPStatus code: 0 solved, 1 almost solved, 2 infeasible, 3 max iterations, "
              "4 numerical error, 5 solver error, -1 not simulated", "int8"),
    FieldSpec("qp_rows", "1", "(S,)", "number of safety rows in the QP", "int16"),
    FieldSpec("qp_slack", "N m", "(S,)", "largest violation of a safety row by the applied torque, rows of unit "
              "norm in the torque (the QP slack, or what the torque limit undid); 0 where every row holds"),
)

FIELD_NAMES = tuple(f.name for f in TRACE_FIELDS)
FIELD_UNITS = {f.name: f.unit for f in TRACE_FIELDS}
#: Shape codes a field may have.
SHAPES = ("(S,)", "(S, n)", "(S, 3)", "(S, K)", "(S, K, L)")


@dataclass
class Trace:
    """Arrays of one scenario plus its outcome: ``TRACE_FIELDS`` and the fields its constraints declared.

    ``fields`` holds the spec of every array. ``status`` is ``"completed"`` or
    ``"diverged"``; after a divergence the remaining samples are NaN and ``message`` says why.
    """

    arrays: dict[str, np.ndarray]
    status: str = "completed"
    message: str = ""
    goal_reached: bool = False
    extra: dict[str, object] = field(default_factory=dict)
    fields: tuple[FieldSpec, ...] = TRACE_FIELDS

    @staticmethod
    def allocate(samples: int, nv: int, n_obstacles: int, n_links: int,
                 extra_fields: tuple[FieldSpec, ...] = ()) -> Trace:
        """Arrays of the right shapes, filled with NaN (zeros for integer fields)."""
        return allocate_traces(1, samples, nv, [n_obstacles], n_links, extra_fields)[1][0]

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def samples(self) -> int:
        """Number of samples S."""
        return len(self.arrays["t"])


def goal_condition(goal_error: np.ndarray, goal_velocity: np.ndarray, tolerance: float, velocity: float) -> np.ndarray:
    """The success test's condition at each sample: the end-effector within ``tolerance`` [m] of the goal,
    moving toward it at most ``velocity`` [m/s]; False where nothing was recorded (NaN)."""
    return (goal_error <= tolerance) & (goal_velocity <= velocity)


def reached_goal(goal_error: np.ndarray, goal_velocity: np.ndarray, tolerance: float, velocity: float,
                 samples: int) -> bool:
    """Success test: ``goal_condition`` at each of the last ``samples`` samples."""
    held = goal_condition(goal_error[-samples:], goal_velocity[-samples:], tolerance, velocity)
    return bool(len(held) == samples and held.all())


def truncated(trace: Trace, samples: int, tolerance: float, velocity: float, success_samples: int) -> Trace:
    """``trace`` judged over its first ``samples`` samples, as a run of that duration records it.

    A step depends only on the steps before it and on the human's path, which the scenario stores, so
    the first samples of a longer run are those of the shorter run, bit for bit. A divergence after the
    kept samples is dropped, as the shorter run never saw it (nor judges its last sample's step), and
    the success test (``reached_goal`` with ``tolerance`` [m], ``velocity`` [m/s] and
    ``success_samples``) is taken again at the new last samples; a trace read without goal_error and
    goal_velocity keeps goal_reached False. The arrays are views of ``trace``'s.
    """
    if not 1 <= samples <= trace.samples:
        raise ValueError(f"cannot keep {samples} samples of a trace of {trace.samples}")
    arrays = {name: value[:samples] for name, value in trace.arrays.items()}
    status, message = trace.status, trace.message
    if status == "diverged" and np.isfinite(arrays["t"][-1]):  # it diverged after the kept samples
        status, message = "completed", ""
    goal = status == "completed" and "goal_error" in arrays and "goal_velocity" in arrays and reached_goal(
        arrays["goal_error"], arrays["goal_velocity"], tolerance, velocity, success_samples)
    return Trace(arrays, status, message, goal, dict(trace.extra), trace.fields)


#: Shape codes of the fields with the same shape in every trace of a batch.
_SHARED_SHAPES = ("(S,)", "(S, n)", "(S, 3)")


def check_fields(fields: tuple[FieldSpec, ...]) -> None:
    """Raise ValueError for a field with an unknown shape code or a name used twice."""
    names = [f.name for f in fields]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"trace fields declared twice: {', '.join(twice)}")
    for f in fields:
        if f.shape not in SHAPES:
            raise ValueError(f"trace field {f.name}: shape {f.shape} is not one of {', '.join(SHAPES)}")


def allocate_traces(
    count: int, samples: int, nv: int, n_obstacles: list[int], n_links: int,
    extra_fields: tuple[FieldSpec, ...] = (),
) -> tuple[dict[str, np.ndarray], list[Trace]]:
    """``count`` traces of ``TRACE_FIELDS`` and ``extra_fields``, each at its blank value.

    The core fields whose shape does not depend on the obstacles are views of one array
    per field, (S, count, ...) with the traces on the second axis, returned as the first
    element: a lockstep loop records step k of every trace with ``shared[name][k] = values``.
    """
    fields = TRACE_FIELDS + tuple(extra_fields)
    check_fields(fields)
    shapes = {"(S,)": (samples,), "(S, n)": (samples, nv), "(S, 3)": (samples, 3)}
    shared = {
        spec.name: spec.blank((samples, count, *shapes[spec.shape][1:]))
        for spec in TRACE_FIELDS
        if spec.shape in _SHARED_SHAPES
    }
    traces = []
    for b, k in enumerate(n_obstacles):
        arrays = {}
        for spec in fields:
            if spec.name in shared:
                arrays[spec.name] = shared[spec.name][:, b]
            else:
                arrays[spec.name] = spec.blank({**shapes, "(S, K)": (samples, k),
                                                "(S, K, L)": (samples, k, n_links)}[spec.shape])
        traces.append(Trace(arrays, fields=fields))
    return shared, traces
