"""The safety-constraint interface, and the constraints of a run built from its config.

A safety constraint is an object with

    fields:  tuple[trace.FieldSpec, ...]   the diagnostics it records (name, unit, shape)
    predicts: bool                         whether it reads the pose predicted for the end of the step
    compute(context: SafetyContext) -> (ConstraintRows, {field name: value of this sample})

whose rows are on the actuator torque (``rows.ConstraintRows``, A tau <= b); the QP builder
alone maps them to its decision variable, stacks them and adds the torque limit. The
simulation records each declared field at every sample where the constraint ran, and the
store and the analysis take the fields from the trace. A new constraint is a module with
such a class, its options model in ``config.py`` (an entry of ``constraints.safety``) and
one line in ``CONSTRAINT_TYPES``.
"""

from __future__ import annotations

from typing import Protocol

from ..config import Config
from ..trace import FieldSpec, check_fields
from .barrier import SpeedBarrier
from .contact import ContactForce
from .context import SafetyContext
from .impact import ImpactEnergy
from .joint_velocity import JointVelocity
from .rows import ConstraintRows


class SafetyConstraint(Protocol):
    """Rows A tau <= b of one safety constraint at each step, and the diagnostics it records."""

    fields: tuple[FieldSpec, ...]
    predicts: bool

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]: ...


#: ``type`` of a ``constraints.safety`` entry -> factory(options, config).
CONSTRAINT_TYPES = {
    "impact_energy": lambda options, config: ImpactEnergy(options, config.limits),
    "contact_force": lambda options, config: ContactForce(options, config.limits.force_safe, config.human.radius),
    "speed_barrier": lambda options, config: SpeedBarrier(options, config.limits),
    "joint_velocity": lambda options, config: JointVelocity(options),
}


def build_constraints(config: Config) -> tuple[SafetyConstraint, ...]:
    """The safety constraints listed under ``config.constraints.safety``, in that order."""
    constraints = tuple(CONSTRAINT_TYPES[entry.type](entry, config) for entry in config.constraints.safety)
    check_fields(tuple(f for c in constraints for f in c.fields))
    return constraints


def constraint_fields(constraints: tuple[SafetyConstraint, ...]) -> tuple[FieldSpec, ...]:
    """Every field the constraints declare, in order."""
    return tuple(f for c in constraints for f in c.fields)
