"""Contact-force constraint, one row per link in contact (paper eq. 6, 16-18, 25, 26).

For a contact point c on a link within the contact radius of obstacle o, the force
the robot applies toward the human is

    F_cphi = u_cphi^T pinv(J_{c,v}^T) tau = J_F tau,     u_cphi = -u_oc (from c to o)

and the row keeps it at most F_safe:

    torque form (25):        J_F tau     <= F_safe
    acceleration form (26):  J_F M ddq   <= F_safe + J_F (tau_e - gamma)

A contact Jacobian whose spectral norm is below ``degenerate_norm`` (a contact at a
joint axis, e.g. joint 2) has a huge pseudo-inverse; such contacts are flagged in the
diagnostics, not hidden, and their rows are kept as the paper does. A Jacobian of large norm
can still be nearly rank-deficient (a contact point just off a joint's origin, moved in one
direction only by that joint's tiny lever): with ``degenerate_singular`` > 0 it is flagged when
the smallest singular value that the pseudo-inverse inverts is below it.

The force checked at sample k+1 is that of the torque applied over step k, at the contact
point and Jacobian of q_k+1, and a link that touches at k+1 had no row at k. ``ContactForce``
offers both fixes as options: rows for links already within r_phi + an activation distance,
and rows built at the pose predicted for the end of the step.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from ..config import ContactForceConfig
from ..human import Contacts, contacts_from_nearest
from ..robot import RobotState
from ..trace import FieldSpec
from .context import SafetyContext
from .rows import ConstraintRows, Formulation, check_formulation, read_only


@dataclass(frozen=True)
class ContactDiagnostics:
    """Per (obstacle, link) contact quantities, NaN where not in contact; maps are (K, L).

    Attributes:
        force_map: J_F = u_cphi^T pinv(J_{c,v}^T) per contact, (K, L, nv) [1/m].
        distance: |c - o| [m].
        s: contact point parameter [-].
        degenerate: True where |J_{c,v}| < degenerate_norm, or where its smallest inverted singular
            value is below degenerate_singular (``measure_contacts``).
        jacobian_norm: spectral norm of J_{c,v} [m/rad].
    """

    force_map: np.ndarray
    distance: np.ndarray
    s: np.ndarray
    degenerate: np.ndarray
    jacobian_norm: np.ndarray

    @staticmethod
    def none(shape: tuple[int, int], nv: int) -> ContactDiagnostics:
        """Diagnostics for K obstacles and L links, ``shape`` = (K, L), without any contact.

        One shared instance per (shape, nv), immutable (frozen, read-only arrays): most
        steps of a simulation have no contact and ask for it.
        """
        return _no_contact(tuple(shape), nv)

    def force(self, tau: np.ndarray) -> np.ndarray:
        """F_cphi = J_F tau [N] for the torque ``tau`` [N m], (K, L), NaN where no contact."""
        return self.force_map @ tau


def _nan_diagnostics(shape: tuple[int, int], nv: int) -> ContactDiagnostics:
    """Writable diagnostics of (K, L) = ``shape`` without contact, to be filled."""
    maps = np.full((3,) + shape, np.nan)
    return ContactDiagnostics(np.full(shape + (nv,), np.nan), maps[0], maps[1], np.zeros(shape, dtype=bool), maps[2])


@functools.lru_cache(maxsize=None)
def _no_contact(shape: tuple[int, int], nv: int) -> ContactDiagnostics:
    diag = _nan_diagnostics(shape, nv)
    # Copies: each array must own its data for read_only to lock it (a view of a writable
    # stack could be made writable again).
    return ContactDiagnostics(*(read_only(getattr(diag, f.name).copy()) for f in dataclasses.fields(diag)))


def force_maps(contacts: Contacts) -> np.ndarray:
    """pinv(J_{c,v}^T) of each contact, (n, 3, nv) [1/m]: the force F [N] in world whose joint torque
    J_c^T F is nearest to tau is pinv(J_c^T) tau."""
    # Batched; numpy's cutoff matches MATLAB's.
    return np.linalg.pinv(np.swapaxes(contacts.jacobian, 1, 2))


#: numpy.linalg.pinv's default cutoff, which ``force_maps`` uses: it inverts the singular values above
#: this times the largest and sets the others to zero [-].
PINV_CUTOFF = 1e-15


def smallest_inverted_singular_values(singular_values: np.ndarray) -> np.ndarray:
    """Per contact Jacobian J_c, from its singular values (n, 3) in decreasing order
    (``numpy.linalg.svd(J, compute_uv=False)``): the smallest above PINV_CUTOFF times the largest, the one
    pinv(J_c^T) inverts, (n,) [m/rad] (inf for J_c = 0). The force map amplifies a torque by up to 1 / that."""
    return np.where(singular_values > PINV_CUTOFF * singular_values[:, :1], singular_values, np.inf).min(axis=1)


def force_rows(contacts: Contacts) -> np.ndarray:
    """J_F = u_cphi^T pinv(J_{c,v}^T) of each contact, (n, nv) [1/m]: F_cphi = J_F tau [N]."""
    return np.einsum("ni,nij->nj", -contacts.normal, force_maps(contacts))


def centre_distances(contacts: Contacts, link_radii: tuple[float, ...] | None,
                     obstacle_radii: tuple[float, ...] | None) -> np.ndarray:
    """|o - p| of each contact, (n,) [m]: the distance of the obstacle's centre o to the link's axis point
    p, d + r_link + r_o (d the signed surface gap of ``Contacts.distance``; None: radii 0, and then it is d
    itself)."""
    distance = contacts.distance
    if link_radii is not None:
        distance = distance + np.asarray(link_radii)[contacts.link]
    if obstacle_radii is not None:
        distance = distance + np.asarray(obstacle_radii)[contacts.obstacle]
    return distance


def guarded_force_rows(contacts: Contacts, normal_guard: float, limits: np.ndarray,
                       radii: tuple[tuple[float, ...] | None, tuple[float, ...] | None] = (None, None),
                       whole_force_gap: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``force_rows`` and their bounds ``limits`` (one per contact [N]), except for contacts whose obstacle
    centre is nearer than ``normal_guard`` [m] to the link's axis (``centre_distances`` with ``radii`` =
    (link radii, obstacle radii), None: 0), or whose surface gap ``contacts.distance`` is below
    ``whole_force_gap`` [m].

    There the normal u_cphi = (p - o) / |o - p| is ill-defined (a sideways motion dx turns it by about
    dx / |o - p|), so the force toward the human at the next sample may point elsewhere. Those contacts
    get rows on every component of the force instead, +-e_i^T pinv(J_c^T) (six rows, world axes): with
    the bound F_lim / sqrt(3) on each, |F| <= F_lim whatever the normal (see ``ContactForce``). A
    sphere's or a capsule's normal is well defined at its surface; ``whole_force_gap`` bounds the whole
    force there too, which also caps the force that pulls the link away or holds it up.
    """
    maps = force_maps(contacts)
    # 0 turns either test off (a capsule's or a sphere's gap is negative inside it).
    near = np.zeros(contacts.count, dtype=bool)
    if normal_guard > 0:
        near |= centre_distances(contacts, *radii) < normal_guard
    if whole_force_gap > 0:
        near |= contacts.distance < whole_force_gap
    rows = [np.einsum("ni,nij->nj", -contacts.normal[~near], maps[~near])]
    bounds = [limits[~near]]
    for m, limit in zip(maps[near], limits[near]):
        rows.append(np.concatenate([m, -m]) * math.sqrt(3.0))  # row <= F_lim  <=>  +-F_i <= F_lim / sqrt(3)
        bounds.append(np.full(2 * len(m), limit))
    return np.vstack(rows), np.concatenate(bounds)


def measure_contacts(contacts: Contacts, nv: int, degenerate_norm: float = 1e-3,
                     degenerate_singular: float = 0.0) -> ContactDiagnostics:
    """Force maps, distances and degenerate flags of ``contacts`` (``human.find_contacts``): a contact is
    degenerate where |J_c| < ``degenerate_norm`` [m/rad], or, with ``degenerate_singular`` > 0 [m/rad],
    where J_c's smallest inverted singular value (``smallest_inverted_singular_values``) is below it."""
    if contacts.count == 0:
        return ContactDiagnostics.none(contacts.distance_map.shape, nv)
    diag = _nan_diagnostics(contacts.distance_map.shape, nv)
    # The spectral norm is the largest singular value: one SVD serves both tests.
    singular_values = np.linalg.svd(contacts.jacobian, compute_uv=False)
    jac_norm = singular_values[:, 0]
    idx = (contacts.obstacle, contacts.link)
    diag.force_map[idx] = force_rows(contacts)
    diag.distance[idx] = contacts.distance
    diag.s[idx] = contacts.s
    diag.degenerate[idx] = jac_norm < degenerate_norm
    if degenerate_singular > 0:
        diag.degenerate[idx] |= smallest_inverted_singular_values(singular_values) < degenerate_singular
    diag.jacobian_norm[idx] = jac_norm
    return diag


def contact_force_rows(
    state: RobotState,
    contacts: Contacts,
    tau_external: np.ndarray,
    force_safe: float,
    formulation: Formulation = "torque",
    degenerate_norm: float = 1e-3,
    degenerate_singular: float = 0.0,
) -> tuple[ConstraintRows, ContactDiagnostics]:
    """The paper's contact-force rows: one per (obstacle, link) in contact.

    Args:
        state: robot state at step k.
        contacts: ``human.find_contacts`` at that state.
        tau_external: tau_e at step k, (nv,) [N m].
        force_safe: F_safe [N].
        formulation: ``"torque"`` (eq. 25) or ``"acceleration"`` (eq. 26).
        degenerate_norm: flag contact Jacobians with a smaller spectral norm [m/rad].
        degenerate_singular: flag those whose smallest inverted singular value is smaller [m/rad] (0: off).
    """
    check_formulation(formulation)
    nv = len(state.dq)
    diag = measure_contacts(contacts, nv, degenerate_norm, degenerate_singular)
    if contacts.count == 0:
        return ConstraintRows.empty(nv, formulation), diag
    rows = ConstraintRows(diag.force_map[contacts.obstacle, contacts.link], np.full(contacts.count, float(force_safe)),
                          "torque")
    if formulation == "torque":
        return rows, diag
    return rows.in_acceleration(state.mass_matrix, state.gamma - np.asarray(tau_external, dtype=float)), diag


class ContactForce:
    """The contact-force rows; with the default options exactly the paper's (eq. 25).

    Options (``ContactForceConfig``): ``activation_distance`` (rows for every link within
    r_phi + that distance [m], at its nearest point, so the first contact sample is already
    limited), ``pose`` (rows from the current pose, from the pose predicted for the end of the
    step, or both), ``normal_guard`` (contacts nearer than that to the obstacle's centre bound the
    whole force, ``guarded_force_rows``), ``whole_force_gap`` (so do contacts whose surface gap is below
    it) and ``margin`` (F_safe (1 - margin)).
    """

    def __init__(self, options: ContactForceConfig, force_safe: float, radius: float):
        self.options, self.radius = options, radius
        # The bound of a context without obstacles (a body part's own F_safe otherwise, ``limits``).
        self.force_limit = float(force_safe) * (1.0 - options.margin)
        self.paper = (options.activation_distance == 0 and options.pose == "current" and options.normal_guard == 0
                      and options.whole_force_gap == 0)
        self.predicts = options.pose != "current"
        self.fields: tuple[FieldSpec, ...] = () if self.paper else (
            FieldSpec("force_rows", "1", "(S,)", "contact-force rows in the QP (links within r_phi + "
                      "contact_force.activation_distance, at the current and/or predicted pose)", "int16"),
        )

    def compute(self, context: SafetyContext) -> tuple[ConstraintRows, dict[str, object]]:
        """Rows A tau <= b on the torque, and the declared diagnostics."""
        nv = len(context.state.dq)
        if self.paper:
            contacts = context.contacts
            if contacts is None or contacts.count == 0:
                return ConstraintRows.empty(nv, "torque"), {}
            a = context.contact.force_map[contacts.obstacle, contacts.link]
            return ConstraintRows(a, self.limits(context, contacts.obstacle), "torque"), {}
        reach = self.radius + self.options.activation_distance
        poses = []
        if self.options.pose in ("current", "both"):
            poses.append((context.state, context.nearest.links))
        if self.options.pose in ("predicted", "both"):
            predicted = context.predicted()
            poses.append((predicted.state, predicted.nearest.links))
        blocks = []
        obstacle_radii = None if context.obstacles is None else context.obstacles.radii
        for state, links in poses:
            if any(n[1] < reach for row in links for n in row):
                near = contacts_from_nearest(state, links, reach)
                blocks.append(guarded_force_rows(near, self.options.normal_guard, self.limits(context, near.obstacle),
                                                 (state.radii, obstacle_radii), self.options.whole_force_gap))
        if not blocks:
            return ConstraintRows.empty(nv, "torque"), {"force_rows": 0}
        a, b = np.vstack([a for a, _ in blocks]), np.concatenate([b for _, b in blocks])
        return ConstraintRows(a, b, "torque"), {"force_rows": len(a)}

    def limits(self, context: SafetyContext, obstacle: np.ndarray) -> np.ndarray:
        """(1 - margin) F_safe of the sphere of each contact (``obstacle`` indices), (n,) [N]."""
        if context.obstacles is None:
            return np.full(len(obstacle), self.force_limit)
        return context.obstacles.force_safe[obstacle] * (1.0 - self.options.margin)
