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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import LimitsConfig
from ..geometry import Approach, approaching_point, point_jacobian
from ..robot import RobotState
from .rows import ConstraintRows, Formulation


def energy_limit(distance: float | np.ndarray, limits: LimitsConfig) -> float | np.ndarray:
    """E_lim(d) [J] (eq. 14): E_safe up to d_safe, then growing by kappa_E per metre."""
    if isinstance(distance, float):  # the per-step case: plain float arithmetic
        excess = max(distance - limits.distance_safe, 0.0)
    else:
        excess = np.maximum(np.asarray(distance, dtype=float) - limits.distance_safe, 0.0)
    return limits.energy_safe + limits.energy_slope * excess


@dataclass
class ImpactDiagnostics:
    """Per-obstacle quantities of the approaching point, NaN where there is none; each (K,).

    Attributes:
        energy: E_imp [J].
        limit: E_lim(d) [J].
        distance: |o - p_a| [m].
        velocity: v_ap, speed of p_a toward o [m/s].
        mass: m_ap [kg] (inf when J_ap M^-1 J_ap^T = 0).
        jacobian_norm: |J_ap| [m/rad].
        link: link of p_a, 1-based [-].
        s: position of p_a on its link [-].
        row_jacobian: J_ap, (K, nv) [m/rad].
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


#: The eight scalar diagnostics of an obstacle without an approaching point.
_NO_APPROACH = (math.nan,) * 8


def impact_energy_rows(
    state: RobotState,
    obstacles: np.ndarray,
    tau_external: np.ndarray,
    dt: float,
    limits: LimitsConfig,
    formulation: Formulation = "torque",
) -> tuple[ConstraintRows, ImpactDiagnostics]:
    """One impact-energy row per obstacle that has an approaching point.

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
    obstacles = np.atleast_2d(np.asarray(obstacles, dtype=float))
    approaches = [approaching_point(state.points, state.point_velocities, o) for o in obstacles]
    return impact_rows_at(state, approaches, tau_external, dt, limits, formulation)


def impact_rows_at(
    state: RobotState,
    approaches: list[Approach | None],
    tau_external: np.ndarray,
    dt: float,
    limits: LimitsConfig,
    formulation: Formulation = "torque",
    with_rows: bool = True,
) -> tuple[ConstraintRows, ImpactDiagnostics]:
    """``impact_energy_rows`` given each obstacle's ``geometry.approaching_point`` (None where none).

    ``with_rows=False`` computes the diagnostics only (no rows): a simulation without the
    impact constraint still records them.
    """
    nv = len(state.dq)
    # The scalar diagnostics are gathered as floats, one tuple per obstacle in field order, and
    # turned into arrays once: item assignment into NaN-filled arrays costs more per step.
    values = []
    row_jacobian = np.full((len(approaches), nv), np.nan)
    rows_a, rows_b = [], []
    free_acceleration = None
    for k, found in enumerate(approaches):
        if found is None:
            values.append(_NO_APPROACH)
            continue
        link, s, distance, u = found
        j_ap = u @ point_jacobian(state.point_jacobians, link, s)
        minv_jt = state.mass_matrix_inv @ j_ap
        inv_mass = float(j_ap @ minv_jt)
        velocity = float(j_ap @ state.dq)
        e_lim = float(energy_limit(distance, limits))
        speed_limit = math.sqrt(2.0 * e_lim * max(inv_mass, 0.0))
        if inv_mass > 0:
            mass, energy = 1.0 / inv_mass, 0.5 * velocity * velocity / inv_mass
        else:
            # J_ap = 0 (a point on a joint axis): infinite mass but zero speed, so no energy.
            mass, energy = math.inf, 0.0
        values.append((energy, e_lim, distance, velocity, mass, math.sqrt(j_ap @ j_ap), link + 1, s))
        row_jacobian[k] = j_ap
        if not with_rows:
            continue
        if formulation == "torque":
            if free_acceleration is None:
                free_acceleration = state.mass_matrix_inv @ (tau_external - state.gamma)
            # M^-1 is symmetric, so J_ap M^-1 = (M^-1 J_ap^T)^T.
            rows_a.append(dt * minv_jt)
            rows_b.append(speed_limit - j_ap @ (state.dq + dt * free_acceleration))
        else:
            rows_a.append(dt * j_ap)
            rows_b.append(speed_limit - velocity)
    diag = ImpactDiagnostics(*np.array(values, dtype=float).reshape(-1, 8).T, row_jacobian=row_jacobian)
    if not rows_a:
        return ConstraintRows.empty(nv, formulation), diag
    return ConstraintRows(np.array(rows_a), np.array(rows_b), formulation), diag
