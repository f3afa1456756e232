"""Speed barrier: a discrete control-barrier form of the impact-energy limit (docs/method.md).

For every link and obstacle, at the link's nearest point p (distance d, unit direction u
toward the obstacle, J_p = u^T J_{p,v}, inverse effective mass w = J_p M^-1 J_p^T), the
speed margin

    h = v_lim(d) - max(v, 0),    v = J_p dq,    v_lim(d) = sqrt(2 (1 - margin) E_lim(d) w)

is >= 0 exactly when E_imp = 1/2 v^2 / w <= (1 - margin) E_lim(d) (a receding point has
h = v_lim). The rows keep

    h_k+1 >= (1 - alpha) max(h_k, 0)

with h_k+1 taken at the pose predicted for the end of the step (its d, u, J_p and w) and
v_k+1 = J_p dq_k+1 linear in the torque:

    dt J_p M^-1 tau <= v_lim(d_k+1) - (1 - alpha) max(h_k, 0) - J_p (dq + dt M^-1 (tau_e - gamma))

alpha = 1 is the one-step-exact limit; alpha < 1 lets the approach speed close at most the
fraction alpha of its margin per step, so the robot starts braking before it reaches the
limit. With ``braking_deceleration`` a_b > 0, v_lim(d) is further capped at
sqrt(v_c^2 + 2 a_b (d - r)) (v_c the speed limit at E_safe, r the distance of the cap's floor,
d_safe): the point's speed stays one from which a deceleration a_b brings it to the contact
limit by the time it reaches d_safe.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import LimitsConfig, SpeedBarrierConfig
from ..geometry import ZERO_DISTANCE, point_jacobian
from ..robot import RobotState
from ..trace import FieldSpec
from .context import SafetyContext
from .impact import energy_limit, speed_row
from .rows import ConstraintRows


class SpeedBarrier:
    """Discrete control-barrier rows on every link's approach speed margin (see the module docstring)."""

    fields = (
        FieldSpec("barrier_margin", "m/s", "(S, K)", "smallest speed margin h_k over the links, per obstacle"),
        FieldSpec("barrier_rows", "1", "(S,)", "speed-barrier rows in the QP", "int16"),
    )

    def __init__(self, options: SpeedBarrierConfig, limits: LimitsConfig):
        self.options, self.limits = options, limits

    def speed_limit(self, distance: float, inv_mass: float) -> float:
        """v_lim(d) [m/s] for a point with inverse effective mass ``inv_mass`` [1/kg]."""
        opt, scale = self.options, 2.0 * (1.0 - self.options.margin) * max(inv_mass, 0.0)
        limit = math.sqrt(scale * float(energy_limit(distance, self.limits)))
        if opt.braking_deceleration > 0:
            floor = self.limits.distance_safe
            reserve = scale * self.limits.energy_safe + 2.0 * opt.braking_deceleration * max(distance - floor, 0.0)
            limit = min(limit, math.sqrt(reserve))
        return limit

    def _terms(self, state: RobotState, link: int, s: float, distance: float, offset) -> tuple[np.ndarray, float]:
        j = (np.array(offset) / distance) @ point_jacobian(state.point_jacobians, link, s)
        return j, self.speed_limit(distance, float(j @ state.mass_matrix_inv @ j))

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]:
        """Rows A tau <= b on the torque, and the smallest margin per obstacle."""
        state, keep = context.state, 1.0 - self.options.decay
        predicted = context.predicted()
        rows_a, rows_b = [], []
        margins = np.full(len(context.obstacles), np.nan)
        for k, (now, then) in enumerate(zip(context.nearest.links, predicted.nearest.links)):
            for link, ((s, d, offset), (s1, d1, offset1)) in enumerate(zip(now, then)):
                if d <= ZERO_DISTANCE or d1 <= ZERO_DISTANCE:
                    continue
                j, limit = self._terms(state, link, s, d, offset)
                margin = limit - max(float(j @ state.dq), 0.0)
                margins[k] = margin if np.isnan(margins[k]) else min(margins[k], margin)
                j1, limit1 = self._terms(predicted.state, link, s1, d1, offset1)
                a, b = speed_row(state.mass_matrix_inv @ j1, j1, limit1, context, keep * max(margin, 0.0))
                rows_a.append(a)
                rows_b.append(b)
        rows = ConstraintRows(np.array(rows_a), np.array(rows_b), "torque") if rows_a else \
            ConstraintRows.empty(len(state.dq), "torque")
        return rows, {"barrier_margin": margins, "barrier_rows": rows.count}
