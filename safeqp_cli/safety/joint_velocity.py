"""Joint-velocity limit: |dq_k+1| <= dq_max at the end of every step.

With the explicit step of the simulation, dq_k+1 = dq + dt M^-1 (tau + tau_e - gamma) is linear
in the torque, so the limit is 2 nv rows

    +-dt M^-1 tau <= dq_max -+ (dq + dt M^-1 (tau_e - gamma)).

It bounds the kinetic energy a link can bring to a human whatever else the rows do, and caps
the two ways a joint runs away in this setting: the explicit step's instability where
dt B lambda_max(M^-1) > 2, and corrections of the torque-space QP that land on joints of small
inertia (docs/method.md).
"""

from __future__ import annotations

import numpy as np

from ..config import JointVelocityConfig
from ..trace import FieldSpec
from .context import SafetyContext
from .rows import ConstraintRows


class JointVelocity:
    """Rows |dq_k+1,i| <= dq_max on every joint i (see the module docstring)."""

    predicts = False
    fields = (FieldSpec("joint_speed_margin", "rad/s", "(S,)", "smallest dq_max - |dq_k| over the joints"),)

    def __init__(self, options: JointVelocityConfig):
        self.options = options

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]:
        """Rows A tau <= b on the torque, and the smallest margin of this sample."""
        state, limit = context.state, self.options.limit
        # ``speed_rows`` with the Jacobians +-I written out: +-I w is +-w exactly, so the bounds
        # limit -+ w are those of the matrix product, without it.
        free_speed = state.dq + context.dt * context.free_acceleration  # dq_k+1 at tau = 0
        a = context.dt * state.mass_matrix_inv
        a = np.concatenate([a, -a])  # dt (-M^-1) is -(dt M^-1) exactly
        b = np.concatenate([limit - free_speed, limit + free_speed])
        return ConstraintRows(a, b, "torque"), {"joint_speed_margin": limit - float(np.abs(state.dq).max())}
