"""human.py: contact detection and the human's spring-damper force on the robot (docs/method.md, Contact and the
human)."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.config import HumanConfig
from safeqp_cli.geometry import nearest_on_links, point_jacobian, points_at
from safeqp_cli.human import any_contact, contacts_from_nearest, find_contacts, human_reaction
from safeqp_cli.robot import compute_state

HUMAN = HumanConfig()
SUM_TOL = 1e-12  # tau_e sums J^T F terms of order 1e2 N m: rounding relative to the largest component
K_H = 30000.0  # k_h = 30 N/mm [N/m]
R_PHI = 0.01  # contact radius [m]
D_PHI = 0.1  # contact damping [N s/m]
HAND_TOL = 1e-9  # hand forces ~1e2 N from exact decimals; rounding of distances ~1e-16 m times k_h
GEOM_TOL = 1e-12  # distances and unit vectors of the hand case: rounding only [m]


def _hand_state(robot, data, w):
    """q = 0, joint 2 turning at w rad/s about +x: the point (0, 0, 1.35) (link 3, s = 0.5)
    moves with velocity (0, -0.75 w, 0), its point Jacobian is -0.75 in (y, joint 2)."""
    return compute_state(robot, data, np.zeros(6), np.array([0.0, w, 0.0, 0.0, 0.0, 0.0]))


@pytest.mark.parametrize("w", [2.0, -2.0])
def test_human_force_at_known_penetration(robot, data, w):
    """Obstacle 4 mm on the -y side of the middle of link 3 (penetration 6 mm). Moving toward it
    (w > 0, v = 0.75 w): |F_h| = k_h (r - d) + D_phi v; moving away (w < 0): only k_h (r - d).
    F_h points along u_oc = +y (obstacle to robot) and tau_e = J_c^T F_h."""
    d = 0.004
    state = _hand_state(robot, data, w)
    obstacle = np.array([[0.0, -d, 1.35]])
    contacts = find_contacts(state, obstacle, R_PHI)
    assert contacts.count == 1
    assert contacts.link[0] == 2 and contacts.obstacle[0] == 0
    assert contacts.s[0] == pytest.approx(0.5, abs=GEOM_TOL)
    assert contacts.distance[0] == pytest.approx(d, abs=GEOM_TOL)
    np.testing.assert_allclose(contacts.normal[0], [0.0, 1.0, 0.0], rtol=0, atol=GEOM_TOL)
    np.testing.assert_allclose(contacts.jacobian[0], point_jacobian(state.point_jacobians, 2, 0.5), rtol=0, atol=0)

    tau_e, forces = human_reaction(state, contacts, HUMAN)
    speed = 0.75 * w
    magnitude = K_H * (R_PHI - d) + (D_PHI * speed if speed > 0 else 0.0)
    assert np.linalg.norm(forces[0]) == pytest.approx(magnitude, abs=HAND_TOL)
    np.testing.assert_allclose(forces[0], [0.0, magnitude, 0.0], rtol=0, atol=HAND_TOL)
    np.testing.assert_allclose(tau_e, [0.0, -0.75 * magnitude, 0.0, 0.0, 0.0, 0.0], rtol=0, atol=HAND_TOL)
    np.testing.assert_allclose(tau_e, contacts.jacobian[0].T @ forces[0], rtol=0, atol=1e-12)


def test_no_contact_outside_the_radius(robot, data):
    """At 1.2 cm (just outside r_phi = 1 cm) there is no contact: zero tau_e, no forces; the distance map
    still holds every link's closest distance."""
    state = _hand_state(robot, data, 2.0)
    contacts = find_contacts(state, np.array([[0.0, -0.012, 1.35]]), R_PHI)
    assert contacts.count == 0
    assert contacts.distance_map.shape == (1, 6)
    assert contacts.distance_map[0, 2] == pytest.approx(0.012, abs=GEOM_TOL)
    tau_e, forces = human_reaction(state, contacts, HUMAN)
    np.testing.assert_array_equal(tau_e, np.zeros(6))
    assert forces.shape == (0, 3)


def test_contact_at_a_joint_touches_both_links(robot, data):
    """An obstacle 5 mm from joint 4 (the end of link 3 and start of link 4) is in contact with both
    links, one contact each (s = 1 and s = 0), and tau_e sums both forces (paper Fig. 2, findCollisionInfo)."""
    state = _hand_state(robot, data, 0.0)
    contacts = find_contacts(state, np.array([[0.0, -0.005, 1.6]]), R_PHI)
    assert contacts.count == 2
    np.testing.assert_array_equal(contacts.link, [2, 3])
    np.testing.assert_allclose(contacts.s, [1.0, 0.0], rtol=0, atol=GEOM_TOL)
    tau_e, forces = human_reaction(state, contacts, HUMAN)
    single = K_H * (R_PHI - 0.005)
    np.testing.assert_allclose(forces, [[0.0, single, 0.0]] * 2, rtol=0, atol=HAND_TOL)
    expected = sum(contacts.jacobian[n].T @ forces[n] for n in range(2))
    np.testing.assert_allclose(tau_e, expected, rtol=0, atol=1e-12)


def test_several_obstacles_are_indexed(robot, data):
    """With two obstacles, only the one within reach makes a contact, recorded with its obstacle index."""
    state = _hand_state(robot, data, 1.0)
    obstacles = np.array([[3.0, 3.0, 3.0], [0.0, -0.003, 1.85]])
    contacts = find_contacts(state, obstacles, R_PHI)
    assert contacts.count == 1
    assert contacts.obstacle[0] == 1 and contacts.link[0] == 3
    assert contacts.s[0] == pytest.approx(0.5, abs=GEOM_TOL)
    assert contacts.distance_map.shape == (2, 6)


def test_random_contacts_follow_eq32(robot, data, rng, random_state, random_wire_point):
    """On random states with an obstacle within the radius of a random link point: every contact's
    force is (k_h (r - d) + D_phi max(v, 0)) u_oc with v = -u_oc^T J_c dq, d and u_oc from the contact
    point, and tau_e = sum J_c^T F."""
    for _ in range(20):
        q, dq = random_state(speed=2.0)
        state = compute_state(robot, data, q, dq)
        link, base, direction = random_wire_point(state)
        obstacle = base + rng.uniform(0.001, 0.009) * direction
        contacts = find_contacts(state, obstacle[None], R_PHI)
        assert link in contacts.link
        tau_e, forces = human_reaction(state, contacts, HUMAN)
        expected_tau = np.zeros(6)
        for n in range(contacts.count):
            point = points_at(state.points[contacts.link[n] : contacts.link[n] + 2], contacts.s[n : n + 1])[0]
            d = np.linalg.norm(point - obstacle)
            assert d < R_PHI and d == pytest.approx(contacts.distance[n], abs=1e-15)
            u_oc = (point - obstacle) / d
            v = -u_oc @ (contacts.jacobian[n] @ dq)
            force = (K_H * (R_PHI - d) + D_PHI * max(v, 0.0)) * u_oc
            np.testing.assert_allclose(forces[n], force, rtol=1e-12, atol=1e-12)
            expected_tau += contacts.jacobian[n].T @ force
        np.testing.assert_allclose(tau_e, expected_tau, rtol=0, atol=SUM_TOL * np.abs(expected_tau).max())


def test_contacts_from_nearest_is_find_contacts(robot, data, rng, random_state):
    """contacts_from_nearest on nearest_on_links of each obstacle gives find_contacts' Contacts bitwise, and
    any_contact says whether it has any contact; for obstacles in contact with random links and far away."""
    seen = set()
    for _ in range(20):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        link = rng.integers(0, robot.n_links)
        base = points_at(state.points[link : link + 2], np.array([rng.uniform()]))[0]
        near = base + rng.uniform(0.0, 2 * R_PHI) * rng.normal(size=3) / np.sqrt(3)
        for obstacles in (near[None], np.array([near, [5.0, 5.0, 5.0]]), np.array([[5.0, 5.0, 5.0]])):
            expected = find_contacts(state, obstacles, R_PHI)
            nearest = [nearest_on_links(state.points.tolist(), o) for o in obstacles.tolist()]
            contacts = contacts_from_nearest(state, nearest, R_PHI)
            assert any_contact(nearest, R_PHI) == (expected.count > 0)
            seen.add(expected.count > 0)
            for name in ("distance_map", "s_map", "obstacle", "link", "s", "distance", "normal", "jacobian"):
                a, b = getattr(contacts, name), getattr(expected, name)
                assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert seen == {True, False}


# ----------------------------------------------------------------------------- capsule links
CAPSULE_FD_TOL = 1e-7  # central differences of body-fixed points (conftest.body_point_jacobian_fd) [m/rad]


def test_capsule_contact_is_on_the_surface_and_pushes_along_u(capsule_robot, capsule_state, rng, random_wire_point,
                                                              body_point_jacobian_fd):
    """An obstacle r + 0.4 r_phi from a capsule link's axis, off its middle: a contact at d = 0.4 r_phi (the
    surface distance), normal -u, Jacobian that of the surface point held in the link's body (finite
    differences); the human's force lies along the normal and its torque J_c^T F_h equals J_v^T F_h of the
    axis point, since ([u]x J_w)^T F_h = J_w^T (F_h x u) = 0 for F_h parallel to u."""
    for _ in range(4):
        state = capsule_state(speed=1.0)
        link, point, direction = random_wire_point(state, capsule=True)
        r = state.radii[link]
        obstacle = point + (r + 0.4 * R_PHI) * direction
        contacts = find_contacts(state, obstacle[None], R_PHI)
        (c,) = np.flatnonzero(contacts.link == link)
        axis = points_at(state.points[link : link + 2], contacts.s[c : c + 1])[0]
        u = (obstacle - axis) / np.linalg.norm(obstacle - axis)
        assert contacts.distance[c] == pytest.approx(np.linalg.norm(obstacle - axis) - r, abs=GEOM_TOL)
        np.testing.assert_allclose(contacts.normal[c], -u, rtol=0, atol=GEOM_TOL)
        fd = body_point_jacobian_fd(capsule_robot, state.q, link, axis + r * u)
        np.testing.assert_allclose(contacts.jacobian[c], fd, rtol=0, atol=CAPSULE_FD_TOL)

        tau_e, forces = human_reaction(state, contacts, HUMAN)
        assert np.linalg.norm(np.cross(forces[c], u)) <= SUM_TOL * np.linalg.norm(forces[c])
        axis_jacobian = point_jacobian(state.point_jacobians, link, contacts.s[c])
        np.testing.assert_allclose(tau_e, np.einsum("nij,ni->j", contacts.jacobian, forces), rtol=0, atol=SUM_TOL * 1e2)
        np.testing.assert_allclose(contacts.jacobian[c].T @ forces[c], axis_jacobian.T @ forces[c], rtol=0,
                                   atol=SUM_TOL * 1e2)


def test_an_obstacle_inside_a_capsule_is_a_deeper_contact(capsule_robot, capsule_state, rng, random_wire_point):
    """Inside a capsule (0.5 r from the axis, off an interior point) the distance is negative, -0.5 r, the
    normal still points from the obstacle toward the axis, and the spring force is k_h (r_phi - d) > k_h r_phi."""
    for _ in range(3):
        state = capsule_state(speed=0.0)
        link, point, direction = random_wire_point(state, capsule=True)
        r = state.radii[link]
        edge = state.points[link + 1] - state.points[link]
        direction -= (direction @ edge) / (edge @ edge) * edge  # square to the axis: p stays the nearest axis point
        direction /= np.linalg.norm(direction)
        contacts = find_contacts(state, (point + 0.5 * r * direction)[None], R_PHI)
        (c,) = np.flatnonzero(contacts.link == link)
        assert contacts.distance[c] == pytest.approx(-0.5 * r, abs=GEOM_TOL)
        np.testing.assert_allclose(contacts.normal[c], -direction, rtol=0, atol=GEOM_TOL)
        _, forces = human_reaction(state, contacts, HUMAN)
        assert np.linalg.norm(forces[c]) == pytest.approx(K_H * (R_PHI + 0.5 * r), rel=1e-12)
