"""Human-safety inequality rows for a QP: impact energy, contact force, speed barrier, joint velocity.

Each constraint returns plain matrices ``ConstraintRows(A, b)`` meaning ``A tau <= b``
on the actuator torque, together with its diagnostics (``registry.SafetyConstraint``);
only the QP builder maps them to its decision variable and stacks them.
"""

from .barrier import SpeedBarrier
from .contact import ContactDiagnostics, ContactForce, contact_force_rows, measure_contacts
from .measure import measure_step
from .context import PredictedPose, SafetyContext, predict_pose
from .impact import ImpactDiagnostics, ImpactEnergy, energy_limit, impact_energy_rows, measure_approach
from .joint_velocity import JointVelocity
from .registry import CONSTRAINT_TYPES, SafetyConstraint, build_constraints, constraint_fields
from .rows import ConstraintRows

__all__ = [
    "CONSTRAINT_TYPES",
    "ConstraintRows",
    "ContactDiagnostics",
    "ContactForce",
    "ImpactDiagnostics",
    "ImpactEnergy",
    "JointVelocity",
    "PredictedPose",
    "SafetyConstraint",
    "SafetyContext",
    "SpeedBarrier",
    "build_constraints",
    "constraint_fields",
    "contact_force_rows",
    "energy_limit",
    "impact_energy_rows",
    "measure_approach",
    "measure_contacts",
    "measure_step",
    "predict_pose",
]
