"""Impact-energy constraint on the approaching point (paper eq. 9-15, 23, 24).

For each obstacle o with an approaching point p_a (``geometry.approaching_point``):

    u     = (o - p_a) / |o - p_a|                        unit vector toward o
    J_ap  = u^T J_{a,v}                                   (1, nv) [m/rad], eq. 12
    m_ap  = 1 / (J_ap M^-1 J_ap^T)                        effective mass [kg], eq. 10
    v_ap  = J_ap dq                                       speed toward o [m/s], eq. 11
    E_imp = 1/2 m_ap v_ap^2                               [J], eq. 9

and the row keeps the next-step speed within the energy limit, v_ap,k+1 <= sqrt(2 E_lim / m_ap):

    torque form (24):        dt J_ap M^-1 tau <= sqrt(2 E_lim / m_ap) - J_ap (dq + dt M^-1 (tau_e - gamma))
    acceleration form (23):  dt J_ap ddq      <= sqrt(2 E_lim / m_ap) - J_ap dq

sqrt(2 E_lim / m_ap) is evaluated as sqrt(2 E_lim J_ap M^-1 J_ap^T), so an infinite
effective mass gives 0 instead of a division by zero.

On a capsule link p_a is the surface point p + r u facing o (p on the axis) and d = |o - p| - r. Its
Jacobian held in the link's body is J_v - r [u]x J_w, and u^T [u]x = 0, so J_ap = u^T J_v(p) exactly:
J_ap, m_ap, v_ap and E_imp are the axis point's; only E_lim(d) sees the radius, through d.

``ImpactEnergy`` is that constraint with the paper's proposed fixes as options: a row per
link, the limit evaluated where the point will be at the end of the step, a relative
margin, and a guard for the effective-mass singularity at small |J_ap|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..config import ImpactEnergyConfig, LimitsConfig
from ..geometry import Approach, approaching_point, has_direction, point_jacobian, surface_jacobians
from ..robot import RobotState
from ..trace import FieldSpec
from .context import SafetyContext
from .rows import ConstraintRows, Formulation

if TYPE_CHECKING:
    from ..obstacles import Obstacles


def energy_limit(distance: float | np.ndarray, limits: LimitsConfig, energy_safe=None) -> float | np.ndarray:
    """E_lim(d) [J] (eq. 14): E_safe up to d_safe, then growing by kappa_E per metre.

    ``energy_safe`` (a float, or an array like ``distance``) replaces ``limits.energy_safe``: a body
    region's E_safe; kappa_E and d_safe stay the run's whatever the region.
    """
    base = limits.energy_safe if energy_safe is None else energy_safe
    if isinstance(distance, float):  # the per-step case: plain float arithmetic
        excess = max(distance - limits.distance_safe, 0.0)
    else:
        excess = np.maximum(np.asarray(distance, dtype=float) - limits.distance_safe, 0.0)
    return base + limits.energy_slope * excess


@dataclass
class ImpactDiagnostics:
    """Per-obstacle quantities of the approaching point, NaN where there is none; each (K,).

    These are what Table I measures at every sample, in every arm.

    Attributes:
        energy: E_imp [J].
        limit: E_lim(d) [J].
        distance: d, |o - p_a| (a capsule's signed surface distance) [m].
        velocity: v_ap, speed of p_a toward o [m/s], relative to a moving o: J_ap dq - u^T v_o.
        mass: m_ap [kg] (inf when J_ap M^-1 J_ap^T = 0); with limits.mass_model reduced, mu = 1 / (1/m_H + 1/m_ap).
        jacobian_norm: |J_ap| [m/rad].
        link: link of p_a, 1-based [-].
        s: position of p_a on its link [-].
        row_jacobian: J_ap, (K, nv) [m/rad].
        minv_jacobian: M^-1 J_ap^T, (K, nv) [1/(kg m)].
        speed_limit: sqrt(2 E_lim / m_ap) [m/s].
        obstacle_speed: u^T v_o, the obstacle's speed along u [m/s] (None: at rest): v_ap = J_ap dq - u^T v_o.
        row_obstacle_speed: u^T v_o with v_o at the end of the step (``Obstacles.row_velocities``), which
            the row on v_ap,k+1 takes [m/s] (None: at rest).
    """

    energy: np.ndarray
    limit: np.ndarray
    distance: np.ndarray
    velocity: np.ndarray
    mass: np.ndarray
    jacobian_norm: np.ndarray
    link: np.ndarray
    s: np.ndarray
    row_jacobian: np.ndarray
    minv_jacobian: np.ndarray
    speed_limit: np.ndarray
    obstacle_speed: np.ndarray | None = None
    row_obstacle_speed: np.ndarray | None = None


#: The nine scalar diagnostics of an obstacle without an approaching point.
_NO_APPROACH = (math.nan,) * 9


def measure_approach(state: RobotState, approaches: list[Approach | None], limits: LimitsConfig,
                     obstacles: Obstacles | None = None) -> ImpactDiagnostics:
    """E_imp, E_lim and the terms of the paper's row at each obstacle's approaching point (None: none).

    With ``obstacles`` (``obstacles.Obstacles``), each obstacle's own E_safe, its 1/m_H in the reduced
    mass (1/mu = 1/m_H + 1/m_ap, exact for m_H = inf: 1/m_H = 0) and its velocity v_o (the speed
    toward it is relative: J_ap dq - u^T v_o); without, the run's E_safe, the robot's mass, at rest.
    """
    nv = len(state.dq)
    moving = obstacles is not None and obstacles.velocities is not None
    own = obstacles is not None
    obstacle_speed = np.zeros(len(approaches)) if moving else None
    row_speed = np.zeros(len(approaches)) if moving else None
    # The scalar diagnostics are gathered as floats, one tuple per obstacle in field order, and
    # turned into arrays once: item assignment into NaN-filled arrays costs more per step.
    values = []
    row_jacobian = np.full((len(approaches), nv), np.nan)
    minv_jacobian = np.full((len(approaches), nv), np.nan)
    for k, found in enumerate(approaches):
        if found is None:
            values.append(_NO_APPROACH)
            continue
        link, s, distance, u = found
        j_ap = u @ point_jacobian(state.point_jacobians, link, s)
        minv_jt = state.mass_matrix_inv @ j_ap
        inv_mass = float(j_ap @ minv_jt)
        velocity = float(j_ap @ state.dq)
        if own:
            inv_mass += float(obstacles.inv_mass[k])
            e_lim = float(energy_limit(distance, limits, float(obstacles.energy_safe[k])))
            if moving:
                obstacle_speed[k] = float(u @ obstacles.velocities[k])
                row_speed[k] = float(u @ obstacles.row_velocities[k])
                velocity -= obstacle_speed[k]
        else:
            e_lim = float(energy_limit(distance, limits))
        speed_limit = math.sqrt(2.0 * e_lim * max(inv_mass, 0.0))
        if inv_mass > 0:
            mass, energy = 1.0 / inv_mass, 0.5 * velocity * velocity / inv_mass
        else:
            # J_ap = 0 (a point on a joint axis): infinite mass but zero speed, so no energy.
            mass, energy = math.inf, 0.0
        values.append((energy, e_lim, distance, velocity, mass, math.sqrt(j_ap @ j_ap), link + 1, s, speed_limit))
        row_jacobian[k] = j_ap
        minv_jacobian[k] = minv_jt
    columns = np.array(values, dtype=float).reshape(-1, 9).T
    return ImpactDiagnostics(*columns[:8], row_jacobian=row_jacobian, minv_jacobian=minv_jacobian,
                             speed_limit=columns[8], obstacle_speed=obstacle_speed, row_obstacle_speed=row_speed)


def speed_rows(minv_jacobian: np.ndarray, row_jacobian: np.ndarray, speed_limit, context: SafetyContext,
               offset=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Torque rows of J dq_k+1 <= speed_limit - offset, dq_k+1 = dq + dt M^-1 (tau + tau_e - gamma).

    One row (J (nv,), scalars) or several (J (n, nv), (n,) or scalars). ``minv_jacobian`` is
    M_k^-1 J^T (M of this step, which moves the state); ``row_jacobian`` J may belong to another
    pose (the predicted one). M^-1 is symmetric: J M^-1 = (M^-1 J^T)^T.
    """
    dt, state = context.dt, context.state
    return dt * minv_jacobian, speed_limit - offset - row_jacobian @ (state.dq + dt * context.free_acceleration)


def _paper_rows(context: SafetyContext, margin: float) -> tuple[list, list]:
    diag = context.impact
    rows_a, rows_b = [], []
    for k, energy in enumerate(diag.energy.tolist()):
        if energy != energy:  # NaN: no approaching point
            continue
        limit = diag.speed_limit[k] if margin == 0.0 else diag.speed_limit[k] * math.sqrt(1.0 - margin)
        # A moving obstacle: J_ap dq_k+1 - u^T v_o,k+1 <= limit.
        offset = 0.0 if diag.row_obstacle_speed is None else -diag.row_obstacle_speed[k]
        a, b = speed_rows(diag.minv_jacobian[k], diag.row_jacobian[k], limit, context, offset)
        rows_a.append(a)
        rows_b.append(b)
    return rows_a, rows_b


@dataclass(frozen=True)
class LinkPoints:
    """Points on links where rows are built, one entry each: the ``obstacle`` index, ``link``
    (0-based), ``s`` on its axis, signed surface ``distance`` [m] to the obstacle and unit ``direction``
    u toward it (world, (n, 3)); on a capsule the point is the surface point p(s) + r u."""

    obstacle: np.ndarray
    link: np.ndarray
    s: np.ndarray
    distance: np.ndarray
    direction: np.ndarray

    @staticmethod
    def of(found: list) -> LinkPoints:
        """From (obstacle, link, s, d, o - c) tuples (``geometry`` nearest points) with a direction, |d| > 0."""
        if not found:
            return LinkPoints(*(np.zeros(0, dtype=int),) * 2, *(np.zeros(0),) * 2, np.zeros((0, 3)))
        k, link, s, d, offset = zip(*found)
        d = np.array(d)
        return LinkPoints(np.array(k), np.array(link), np.array(s), d, np.array(offset) / d[:, None])

    @property
    def count(self) -> int:
        return len(self.link)

    def take(self, index) -> LinkPoints:
        """The points at ``index`` (an index array or a mask)."""
        return LinkPoints(self.obstacle[index], self.link[index], self.s[index], self.distance[index],
                          self.direction[index])

    def link_jacobians(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """(J_i, J_i+1 - J_i) of each point's link i at ``state``, (n, 3, nv) each [m/rad]."""
        start = state.point_jacobians[self.link]
        return start, state.point_jacobians[self.link + 1] - start

    def axis_jacobians(self, state: RobotState, link_jacobians: tuple | None = None) -> np.ndarray:
        """Jacobians J_i + s (J_i+1 - J_i) of the axis points p(s) at ``state``, (n, 3, nv) [m/rad], from
        ``link_jacobians(state)`` when given."""
        start, along = self.link_jacobians(state) if link_jacobians is None else link_jacobians
        return start + self.s[:, None, None] * along

    def jacobians(self, state: RobotState) -> np.ndarray:
        """Jacobians of the points held fixed in their links' bodies at ``state``, (n, 3, nv) [m/rad]:
        the axis points' on the wire, J_v - r [u]x J_w on a capsule (``geometry.surface_jacobians``)."""
        return surface_jacobians(self.axis_jacobians(state), self.link, self.direction, state.radii,
                                 state.angular_jacobians)

    def obstacle_terms(self, obstacles: Obstacles | None, limits: LimitsConfig, now: bool = False
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(E_safe [J], 1/m_H [1/kg], u^T v_o [m/s]) of each point's obstacle, (n,) each: its body region's
        limit and mass and its speed along u (``obstacles.Obstacles``) at the end of the step, which rows on
        sample k+1 take (``now``: at this sample); None: the run's E_safe, no human mass, at rest."""
        if obstacles is None:
            return np.full(self.count, limits.energy_safe), np.zeros(self.count), np.zeros(self.count)
        velocities = obstacles.velocities if now else obstacles.row_velocities
        speed = np.zeros(self.count) if velocities is None else \
            np.einsum("ni,ni->n", self.direction, velocities[self.obstacle])
        return obstacles.energy_safe[self.obstacle], obstacles.inv_mass[self.obstacle], speed

    def axis_limits(self, state: RobotState, j: np.ndarray, free: np.ndarray, along: np.ndarray | None = None
                    ) -> np.ndarray:
        """``speed_terms``' J_p (n, nv), with each point on a joint axis (|J_p| < AXIS_JACOBIAN, among those
        marked in ``free``) given the direction of J_p of the points next to it on its link.

        Along link i, J_p(s) = u^T (J_i + s (J_i+1 - J_i)); at an end on an axis, u^T J_i = 0, so near it
        J_p = s u^T (J_i+1 - J_i) (at s = 1: -(1 - s) u^T (J_i+1 - J_i)). E_imp = 1/2 (J_p dq)^2 / (J_p M^-1
        J_p^T) does not depend on the scale of J_p: it tends to that of the direction u^T (J_i+1 - J_i), not to
        the 0 of the point on the axis, and the row J_p dq <= sqrt(2 E_lim J_p M^-1 J_p^T) is the same row
        for every scale. Only for a human of infinite mass at rest (``free``): with 1/m_H > 0 or a moving
        human, E_imp near the axis tends to that of the axis point, and its row is kept.

        ``along`` is J_i+1 - J_i of every point (``link_jacobians``), when the caller has it.
        """
        on = free & (np.einsum("ni,ni->n", j, j) < AXIS_JACOBIAN * AXIS_JACOBIAN)
        if not on.any():
            return j
        if along is None:
            along = self.link_jacobians(state)[1]
        # The neighbours' direction of every point, kept where it is on an axis: for the few points of
        # a step, fewer numpy calls than selecting the points first.
        sign = np.where(self.s < 0.5, 1.0, -1.0)  # from s = 0 the points next to it lie at larger s
        return np.where(on[:, None], sign[:, None] * np.einsum("ni,nij->nj", self.direction, along), j)

    def speed_terms(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """(J_p = u^T J (n, nv) [m/rad], J_p M^-1 J_p^T (n,) [1/kg]) at ``state``.

        J is the axis point's Jacobian: u^T [u]x J_w = 0, so a capsule's surface point has the same J_p.
        """
        j = self.projected_jacobians(state)
        return j, inverse_masses(j, state)

    def projected_jacobians(self, state: RobotState, link_jacobians: tuple | None = None) -> np.ndarray:
        """``speed_terms``' J_p = u^T J alone, (n, nv) [m/rad] (``link_jacobians(state)`` when given)."""
        return np.einsum("ni,nij->nj", self.direction, self.axis_jacobians(state, link_jacobians))


def inverse_masses(j: np.ndarray, state: RobotState) -> np.ndarray:
    """J_p M^-1 J_p^T of each row of ``j`` (n, nv) [1/kg], with M^-1 of ``state``."""
    return np.einsum("ni,ni->n", j @ state.mass_matrix_inv, j)


def nearest_points(nearest_links: list) -> LinkPoints:
    """Every link's nearest point to each obstacle (``geometry.WireNearest.links``) that has a direction."""
    return LinkPoints.of([(k, link, s, d, offset) for k, row in enumerate(nearest_links)
                          for link, (s, d, offset) in enumerate(row) if has_direction(d)])


def link_points(context: SafetyContext, predict: bool) -> tuple[RobotState, LinkPoints]:
    """The points of the per-link rows and the state they are taken at.

    At the current pose: each link's approaching point (the nearest point of its approaching part,
    ``geometry.approach_candidates``). At the pose predicted for the end of the step: each link's
    nearest point. Which parts approach at k+1 depends on the torque still to be chosen; but the
    approaching point of a link is either its nearest point or a point of zero approach speed (the
    cut of its approaching part, where E_imp = 0), so the nearest points cover every E_imp at k+1.
    """
    if not predict:
        return context.state, LinkPoints.of([(k, *c) for k, cands in enumerate(context.nearest.candidates)
                                             for c in cands])
    predicted = context.predicted()
    return predicted.state, nearest_points(predicted.nearest.links)


#: |J_p| below which ``LinkPoints.axis_limits`` takes a point for one on a joint axis [m/rad]: rounding of
#: Jacobian entries of order 1 m/rad, far below any |J_p| of a point off the axis by a link's length x 1e-6.
AXIS_JACOBIAN = 1e-9

#: Relative eigenvalue of J M^-1 J^T below which the guard leaves an axis out [-].
GUARD_RANK_TOL = 1e-8


def guard_rows(state: RobotState, jacobian: np.ndarray, energy: float, context: SafetyContext,
               obstacle_velocity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rows bounding a point's whole kinetic energy 1/2 v^T Lambda v <= ``energy`` [J] at step k+1.

    Lambda = (J M^-1 J^T)^-1 is the point's operational-space inertia, ``jacobian`` J its (3, nv)
    point Jacobian at ``state``; E_imp in any direction u is at most 1/2 v^T Lambda v (Rayleigh
    quotient), so the bound protects whatever the direction, without the effective mass along u that
    is singular at small |J_ap|. The ellipsoid is replaced by its inscribed box in Lambda's principal
    axes (w_i, lambda_i the eigenpairs of J M^-1 J^T): |w_i^T J dq_k+1| <= sqrt(2 energy lambda_i / 3),
    two rows per axis; with a moving obstacle (``obstacle_velocity`` v_o [m/s]) on the relative velocity,
    |w_i^T (J dq_k+1 - v_o)|. The robot's Lambda bounds the reduced-mass energy too (mu <= m). Axes with
    lambda_i below GUARD_RANK_TOL lambda_max are left out: the point cannot move along them (a
    rank-deficient J near a joint axis), and a slab of zero width would leave the QP no interior.
    """
    eigenvalues, axes = np.linalg.eigh(jacobian @ state.mass_matrix_inv @ jacobian.T)
    keep = eigenvalues > GUARD_RANK_TOL * eigenvalues[-1]
    directions = np.concatenate([axes.T[keep], -axes.T[keep]])
    j = directions @ jacobian
    bound = np.tile(np.sqrt(2.0 * energy * eigenvalues[keep] / 3.0), 2)
    offset = 0.0 if obstacle_velocity is None else -(directions @ obstacle_velocity)
    return speed_rows(j @ context.state.mass_matrix_inv, j, bound, context, offset)


class ImpactEnergy:
    """The impact-energy rows; with the default options exactly the paper's (eq. 24).

    Options (``ImpactEnergyConfig``): ``per_link`` (a row per link instead of one at the nearest
    approaching point), ``predict`` (rows at the pose predicted for the end of the step, with its
    distance, direction, Jacobian and effective mass), ``margin`` (E_lim (1 - margin)),
    ``min_jacobian_norm`` (below it, ``guard_rows`` replace a row) and ``axis_limit`` (a point on a
    joint axis gets the row of its neighbours on the link, ``LinkPoints.axis_limits``).
    """

    def __init__(self, options: ImpactEnergyConfig, limits: LimitsConfig):
        self.options, self.limits = options, limits
        self.paper = not (options.per_link or options.predict or options.min_jacobian_norm > 0 or options.axis_limit)
        self.predicts = options.predict
        self.fields: tuple[FieldSpec, ...] = ()
        if not self.paper:
            self.fields = (
                FieldSpec("impact_rows", "1", "(S,)", "impact-energy rows in the QP", "int16"),
                FieldSpec("impact_guarded", "1", "(S,)", "points whose |J_ap| was below "
                          "impact_energy.min_jacobian_norm (kinetic-energy guard rows instead)", "int16"),
            )

    def points(self, context: SafetyContext) -> tuple[RobotState, LinkPoints]:
        """Where the rows are built, and the state of that pose.

        Without ``per_link``: one point per obstacle with an approaching point, the paper's; with
        ``predict``, the nearest point at the predicted pose of that point's link (the link the
        paper's row is for; a nearest point elsewhere may recede while this link approaches).
        """
        opt = self.options
        approaching = [(k, a) for k, a in enumerate(context.nearest.approaches) if a is not None]
        if not (opt.per_link or opt.predict):
            return context.state, LinkPoints.of([(k, a.link, a.s, a.distance, a.direction * a.distance)
                                                 for k, a in approaching])
        state, points = link_points(context, opt.predict)
        if not opt.per_link:
            wanted = {(k, a.link) for k, a in approaching}
            keep = [i for i, key in enumerate(zip(points.obstacle.tolist(), points.link.tolist())) if key in wanted]
            points = points.take(np.array(keep, dtype=int))
        return state, points

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]:
        """Rows A tau <= b on the torque, and the declared diagnostics."""
        nv = len(context.state.dq)
        opt = self.options
        if self.paper:
            rows_a, rows_b = _paper_rows(context, opt.margin)
            rows = (ConstraintRows(np.array(rows_a), np.array(rows_b), "torque") if rows_a
                    else ConstraintRows.empty(nv, "torque"))
            return rows, {}
        state, points = self.points(context)
        if not points.count:
            return ConstraintRows.empty(nv, "torque"), {"impact_rows": 0, "impact_guarded": 0}
        link_jacobians = points.link_jacobians(state)  # shared by J_p and the axis limit
        j = points.projected_jacobians(state, link_jacobians)
        energy_safe, inv_human, obstacle_speed = points.obstacle_terms(context.obstacles, self.limits)
        if opt.axis_limit:
            j = points.axis_limits(state, j, (inv_human == 0) & (obstacle_speed == 0), link_jacobians[1])
        # J_p M^-1 J_p^T once, of the rows as the axis limit leaves them (it changes some at most steps).
        inv_mass = inverse_masses(j, state) + inv_human
        energy = energy_limit(points.distance, self.limits, energy_safe) * (1.0 - opt.margin)
        # Without a guard (min_jacobian_norm 0, the default) every point is plain: no masks to apply
        # and a single block of rows, used as it is.
        if opt.min_jacobian_norm > 0:
            guarded = np.sqrt(np.einsum("ni,ni->n", j, j)) < opt.min_jacobian_norm
            if guarded.any():
                return self._guarded_rows(context, state, points, (j, inv_mass, energy, obstacle_speed), guarded)
        a, b = speed_rows(j @ context.state.mass_matrix_inv, j, np.sqrt(2.0 * energy * np.maximum(inv_mass, 0.0)),
                          context, -obstacle_speed)
        return ConstraintRows(a, b, "torque"), {"impact_rows": len(b), "impact_guarded": 0}

    def _guarded_rows(self, context: SafetyContext, state: RobotState, points: LinkPoints, terms: tuple,
                      guarded: np.ndarray) -> tuple[ConstraintRows, dict[str, object]]:
        """``compute``'s rows when some points are ``guarded``: the plain points' rows from ``terms`` =
        (J_p, J_p M^-1 J_p^T + 1/m_H, (1 - margin) E_lim, u^T v_o) of every point, then ``guard_rows``."""
        j, inv_mass, energy, obstacle_speed = terms
        plain = ~guarded
        a, b = speed_rows(j[plain] @ context.state.mass_matrix_inv, j[plain],
                          np.sqrt(2.0 * energy[plain] * np.maximum(inv_mass[plain], 0.0)), context,
                          -obstacle_speed[plain])
        blocks = [(a, b)]
        jacobians = points.take(guarded).jacobians(state)
        velocities = context.obstacles.row_velocities if context.obstacles is not None else None
        blocks += [guard_rows(state, jac, e, context, None if velocities is None else velocities[k])
                   for jac, e, k in zip(jacobians, energy[guarded], points.obstacle[guarded])]
        rows = ConstraintRows(np.vstack([a for a, _ in blocks]), np.concatenate([b for _, b in blocks]), "torque")
        return rows, {"impact_rows": rows.count, "impact_guarded": int(guarded.sum())}


def impact_energy_rows(
    state: RobotState,
    obstacles: np.ndarray,
    tau_external: np.ndarray,
    dt: float,
    limits: LimitsConfig,
    formulation: Formulation = "torque",
) -> tuple[ConstraintRows, ImpactDiagnostics]:
    """The paper's impact-energy rows: one per obstacle that has an approaching point.

    Args:
        state: robot state at step k (``robot.compute_state``).
        obstacles: obstacle centres in world, (K, 3) [m].
        tau_external: tau_e, joint torque of the contact forces at step k, (nv,) [N m].
        dt: time step [s].
        limits: E_safe, d_safe, kappa_E.
        formulation: ``"torque"`` (eq. 24) or ``"acceleration"`` (eq. 23).

    Returns:
        Rows ``A x <= b`` and per-obstacle diagnostics.
    """
    obstacles = np.asarray(obstacles, dtype=float)
    obstacles = obstacles.reshape(0, 3) if obstacles.size == 0 else np.atleast_2d(obstacles)  # [] as no obstacle
    if obstacles.ndim != 2 or obstacles.shape[1] != 3:
        raise ValueError(f"obstacles: expected (K, 3) points x, y, z [m], got shape {obstacles.shape}")
    approaches = [approaching_point(state.points, state.point_velocities, o, state.radii) for o in obstacles]
    return impact_rows_at(state, approaches, tau_external, dt, limits, formulation)


def impact_rows_at(
    state: RobotState,
    approaches: list[Approach | None],
    tau_external: np.ndarray,
    dt: float,
    limits: LimitsConfig,
    formulation: Formulation = "torque",
) -> tuple[ConstraintRows, ImpactDiagnostics]:
    """``impact_energy_rows`` given each obstacle's approaching point (None where none): the caller's own."""
    if not dt > 0:
        raise ValueError(f"dt: the time step must be > 0 [s], got {dt}")
    diag = measure_approach(state, approaches, limits)
    context = SafetyContext(state, None, None, None, np.asarray(tau_external, dtype=float), dt, diag)
    rows_a, rows_b = _paper_rows(context, 0.0)
    nv = len(state.dq)
    rows = (ConstraintRows(np.array(rows_a), np.array(rows_b), "torque") if rows_a
            else ConstraintRows.empty(nv, "torque"))
    return context.in_formulation(rows, formulation), diag
