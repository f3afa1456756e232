"""The human obstacle: contact detection and the force the human exerts on the robot.

A human body part is a point o with a contact sphere of radius r_phi (paper
Sec. III-A). A link is in contact when its closest point c is within r_phi; c is
that link's contact point, so several links can touch one obstacle at once
(paper Fig. 2). The human pushes back as a spring-damper (eq. 32):

    F_h = (k_h (r_phi - d) + D_phi max(v, 0)) u_oc,    tau_e = sum J_{c,v}^T F_h   (eq. 33)

with d = |c - o|, u_oc = (c - o) / d pointing from the obstacle to the robot, and
v = -u_oc^T J_{c,v} dq the speed of c toward the obstacle (damping only while approaching).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import HumanConfig
from .geometry import ZERO_DISTANCE, closest_points, point_jacobian, points_at
from .robot import RobotState


@dataclass
class Contacts:
    """Links within the contact radius of an obstacle, one entry per (obstacle, link) pair.

    Attributes:
        distance_map: closest distance of every link to every obstacle, (K, L) [m].
        s_map: parameter of those closest points, (K, L) [-].
        obstacle: obstacle index of each contact, (n,).
        link: link index of each contact, 0-based, (n,).
        s: contact point parameter on its link, (n,) [-].
        distance: d = |c - o|, (n,) [m].
        normal: u_oc, unit vector from the obstacle to the contact point, (n, 3); zero when d = 0.
        jacobian: J_{c,v}, world-aligned point Jacobian of c, (n, 3, nv) [m/rad].
    """

    distance_map: np.ndarray
    s_map: np.ndarray
    obstacle: np.ndarray
    link: np.ndarray
    s: np.ndarray
    distance: np.ndarray
    normal: np.ndarray
    jacobian: np.ndarray

    @property
    def count(self) -> int:
        """Number of (obstacle, link) contacts."""
        return len(self.link)


def find_contacts(state: RobotState, obstacles: np.ndarray, radius: float) -> Contacts:
    """Contact points of ``state``'s wire model with each obstacle (K, 3) [m] within ``radius`` [m]."""
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    n_links = len(state.points) - 1
    nv = len(state.dq)
    distance_map = np.empty((len(obstacles), n_links))
    s_map = np.empty((len(obstacles), n_links))
    for k, obstacle in enumerate(obstacles):
        s_map[k], distance_map[k] = closest_points(state.points, obstacle)
    obs_idx, link_idx = np.nonzero(distance_map < radius)
    s = s_map[obs_idx, link_idx]
    distance = distance_map[obs_idx, link_idx]
    normal = np.zeros((len(s), 3))
    jacobian = np.empty((len(s), 3, nv))
    for n, (k, link) in enumerate(zip(obs_idx, link_idx)):
        point = points_at(state.points[link : link + 2], s[n : n + 1])[0]
        if distance[n] > ZERO_DISTANCE:
            normal[n] = (point - obstacles[k]) / distance[n]
        jacobian[n] = point_jacobian(state.point_jacobians, link, s[n])
    return Contacts(distance_map, s_map, obs_idx, link_idx, s, distance, normal, jacobian)


def human_reaction(state: RobotState, contacts: Contacts, human: HumanConfig) -> tuple[np.ndarray, np.ndarray]:
    """Force of the human on the robot at each contact and its joint torque.

    Returns:
        (tau_e (nv,) [N m], forces (n, 3) [N] in world).
    """
    nv = len(state.dq)
    if contacts.count == 0:
        return np.zeros(nv), np.zeros((0, 3))
    point_vel = contacts.jacobian @ state.dq
    approach_speed = -np.einsum("ij,ij->i", contacts.normal, point_vel)
    magnitude = human.stiffness * (human.radius - contacts.distance) + human.damping * np.maximum(approach_speed, 0.0)
    forces = magnitude[:, None] * contacts.normal
    tau_e = np.einsum("nij,ni->j", contacts.jacobian, forces)
    return tau_e, forces
