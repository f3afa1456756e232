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

import numpy as np

from ..config import LimitsConfig, SpeedBarrierConfig
from ..trace import FieldSpec
from .context import SafetyContext
from .impact import LinkPoints, energy_limit, nearest_points, speed_rows
from .rows import ConstraintRows


class SpeedBarrier:
    """Discrete control-barrier rows on every link's approach speed margin (see the module docstring)."""

    predicts = True
    fields = (
        FieldSpec("barrier_margin", "m/s", "(S, K)", "smallest speed margin h_k over the links, per obstacle"),
        FieldSpec("barrier_rows", "1", "(S,)", "speed-barrier rows in the QP", "int16"),
    )

    def __init__(self, options: SpeedBarrierConfig, limits: LimitsConfig):
        self.options, self.limits = options, limits

    def speed_limit(self, distance, inv_mass, energy_safe=None):
        """v_lim(d) [m/s] for points with inverse effective mass ``inv_mass`` [1/kg] (floats or arrays) and
        their obstacles' ``energy_safe`` [J] (None: the run's)."""
        opt, scale = self.options, 2.0 * (1.0 - self.options.margin) * np.maximum(inv_mass, 0.0)
        limit = np.sqrt(scale * energy_limit(distance, self.limits, energy_safe))
        if opt.braking_deceleration > 0:
            floor = self.limits.distance_safe
            base = self.limits.energy_safe if energy_safe is None else energy_safe
            reserve = scale * base + 2.0 * opt.braking_deceleration * np.maximum(distance - floor, 0.0)
            limit = np.minimum(limit, np.sqrt(reserve))
        return limit

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]:
        """Rows A tau <= b on the torque, and the smallest margin per obstacle."""
        state, keep = context.state, 1.0 - self.options.decay
        predicted = context.predicted()
        now, then = nearest_points(context.nearest.links), nearest_points(predicted.nearest.links)
        # The rows pair each link's nearest point now with its nearest point at the end of the step.
        pairs = sorted(set(zip(now.obstacle.tolist(), now.link.tolist())) & set(zip(then.obstacle.tolist(),
                                                                                   then.link.tolist())))
        margins = np.full(context.obstacles.count, np.nan)
        if not pairs:
            return ConstraintRows.empty(len(state.dq), "torque"), {"barrier_margin": margins, "barrier_rows": 0}
        now, then = (p.take(np.array([index[pair] for pair in pairs]))
                     for p, index in ((now, _index(now)), (then, _index(then))))
        # On a moving obstacle's relative speed v = J_p dq - u^T v_o, with its region's E_safe and m_H.
        j, inv_mass = now.speed_terms(state)
        energy_safe, inv_human, speed_o = now.obstacle_terms(context.obstacles, self.limits, now=True)
        margin = (self.speed_limit(now.distance, inv_mass + inv_human, energy_safe)
                  - np.maximum(j @ state.dq - speed_o, 0.0))
        np.fmin.at(margins, now.obstacle, margin)
        j1, inv_mass1 = then.speed_terms(predicted.state)
        _, _, speed_o1 = then.obstacle_terms(context.obstacles, self.limits)
        a, b = speed_rows(j1 @ state.mass_matrix_inv, j1, self.speed_limit(then.distance, inv_mass1 + inv_human,
                                                                           energy_safe), context,
                          keep * np.maximum(margin, 0.0) - speed_o1)
        return ConstraintRows(a, b, "torque"), {"barrier_margin": margins, "barrier_rows": len(b)}


def _index(points: LinkPoints) -> dict[tuple[int, int], int]:
    return {(k, link): i for i, (k, link) in enumerate(zip(points.obstacle.tolist(), points.link.tolist()))}
