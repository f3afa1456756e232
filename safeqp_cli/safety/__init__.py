"""Human-safety inequality rows for a QP: impact energy and contact force.

Each constraint returns plain matrices ``ConstraintRows(A, b)`` meaning
``A x <= b`` for the decision variable ``x`` (torque or joint acceleration),
together with its diagnostics. Only the QP builder stacks them.
"""

from .contact import ContactDiagnostics, contact_force_rows
from .impact import ImpactDiagnostics, energy_limit, impact_energy_rows
from .rows import ConstraintRows

__all__ = [
    "ConstraintRows",
    "ContactDiagnostics",
    "ImpactDiagnostics",
    "contact_force_rows",
    "energy_limit",
    "impact_energy_rows",
]
