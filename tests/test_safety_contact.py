"""safety/contact.py: the contact-force rows u_cphi^T pinv(J_c^T) tau <= F_safe (docs/method.md, Rows and the QP)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from safeqp_cli.config import ContactForceConfig
from safeqp_cli.geometry import point_jacobian, points_at
from safeqp_cli.human import find_contacts
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import contact_force_rows
from safeqp_cli.safety.contact import ContactDiagnostics, PINV_CUTOFF, ContactForce, smallest_inverted_singular_values

F_SAFE = 150.0  # [N]
R_PHI = 0.01  # [m]
DT = 0.002  # the paper's time step [s]
DEGENERATE_NORM = 1e-3  # the config default [m/rad]
FORCE_TOL = 1e-9  # pinv(J^T) J^T is a projector up to rounding x condition number (~1e2 here); forces ~1e2 N
HAND_TOL = 1e-10  # hand case: forces of 100 N through a well-conditioned 3x6 pinv


def _contact_case(robot, data, rng, q, link, s, offset):
    """State at q (random dq) and an obstacle ``offset`` [m] from the point s of ``link`` (0-based)."""
    state = compute_state(robot, data, q, rng.normal(0.0, 1.0, 6))
    base = points_at(state.points[link : link + 2], np.array([s]))[0]
    direction = rng.normal(size=3)
    obstacle = base + offset * direction / np.linalg.norm(direction)
    return state, obstacle[None]


def test_force_map_recovers_forces_in_the_range_of_the_jacobian(robot, data, rng):
    """For every contact on random states (links 2..6, including the rank-2 link 2): the force map
    u_cphi^T pinv(J_c^T) applied to tau = J_c^T F gives u_cphi^T F for any F = J_c x in the range of J_c,
    with u_cphi = -u_oc pointing from the contact point to the obstacle."""
    checked_links = set()
    for _ in range(30):
        link = int(rng.integers(1, robot.n_links))
        state, obstacle = _contact_case(robot, data, rng, rng.uniform(-np.pi, np.pi, 6), link,
                                        rng.uniform(0.2, 0.8), 0.005)
        contacts = find_contacts(state, obstacle, R_PHI)
        rows, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE)
        assert rows.count == contacts.count >= 1
        for n in range(contacts.count):
            jac = contacts.jacobian[n]
            u_cphi = -contacts.normal[n]
            force_map = diag.force_map[0, contacts.link[n]]
            np.testing.assert_array_equal(rows.A[n], force_map)
            for _ in range(3):
                force = jac @ rng.normal(0.0, 50.0, 6)
                np.testing.assert_allclose(force_map @ (jac.T @ force), u_cphi @ force, rtol=0,
                                           atol=FORCE_TOL * (1 + np.abs(force).max()))
            checked_links.add(int(contacts.link[n]))
        np.testing.assert_array_equal(rows.b, np.full(contacts.count, F_SAFE))
    assert {1, 2, 3, 4, 5} <= checked_links


def test_force_sign_by_hand(robot, data):
    """q = 0, obstacle 5 mm on the -y side of link 3's middle: pushing the contact point toward the
    obstacle with 100 N (tau = J_c^T (100 u_cphi), u_cphi = -y) is a force of +100 N; pulling away is -100 N."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    contacts = find_contacts(state, np.array([[0.0, -0.005, 1.35]]), R_PHI)
    rows, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE)
    assert rows.count == 1 and rows.variable == "torque"
    u_cphi = np.array([0.0, -1.0, 0.0])
    jac = contacts.jacobian[0]
    assert rows.A[0] @ (jac.T @ (100.0 * u_cphi)) == pytest.approx(100.0, abs=HAND_TOL)
    assert rows.A[0] @ (jac.T @ (-100.0 * u_cphi)) == pytest.approx(-100.0, abs=HAND_TOL)
    assert diag.force(jac.T @ (100.0 * u_cphi))[0, 2] == pytest.approx(100.0, abs=HAND_TOL)


def test_acceleration_form_is_the_torque_form_mapped(robot, data, rng):
    """Acceleration form (26): A = J_F M, b = F_safe + J_F (tau_e - gamma); at ddq = M^-1 (tau + tau_e - gamma)
    its slack equals the torque row's slack at tau."""
    for _ in range(10):
        link = int(rng.integers(2, robot.n_links))
        state, obstacle = _contact_case(robot, data, rng, rng.uniform(-np.pi, np.pi, 6), link, 0.5, 0.004)
        contacts = find_contacts(state, obstacle, R_PHI)
        tau_e = rng.normal(0.0, 20.0, 6)
        torque, _ = contact_force_rows(state, contacts, tau_e, F_SAFE, "torque")
        acc, _ = contact_force_rows(state, contacts, tau_e, F_SAFE, "acceleration")
        assert acc.variable == "acceleration" and acc.count == torque.count
        np.testing.assert_allclose(acc.A, torque.A @ state.mass_matrix, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(acc.b, F_SAFE + torque.A @ (tau_e - state.gamma), rtol=1e-12, atol=1e-10)
        tau = rng.normal(0.0, 100.0, 6)
        ddq = state.mass_matrix_inv @ (tau + tau_e - state.gamma)
        np.testing.assert_allclose(acc.A @ ddq - acc.b, torque.A @ tau - torque.b, rtol=0, atol=1e-8)


def test_a_contact_just_off_a_joint_origin_is_flagged_by_its_smallest_singular_value(robot, data, rng):
    """A contact on link 3 at s = 2e-4 (next to joint 3's origin p3): the joints before move it with levers of
    about a metre, joint 3 with a lever of s |p4 - p3|, so J_c has a large norm and a tiny singular value that
    pinv(J_c^T) inverts (beside, on this arm, an exact zero that it does not). The norm test (the paper's)
    passes it; degenerate_singular above that value flags it, below it does not. A contact mid link 4 passes both."""
    state = compute_state(robot, data, rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, 1.0, 6))
    p3, p4 = state.points[2], state.points[3]
    along = (p4 - p3) / np.linalg.norm(p4 - p3)
    side = np.cross(along, rng.normal(size=3))
    obstacle = p3 + 2e-4 * np.linalg.norm(p4 - p3) * along + 0.005 * side / np.linalg.norm(side)
    contacts = find_contacts(state, obstacle[None], R_PHI)
    on_link_3 = list(contacts.link).index(2)
    values = np.linalg.svd(contacts.jacobian[on_link_3], compute_uv=False)
    smallest = smallest_inverted_singular_values(np.linalg.svd(contacts.jacobian, compute_uv=False))[on_link_3]
    assert smallest == values[values > PINV_CUTOFF * values[0]].min()
    assert 0 < smallest < 1e-3 and values[0] > 100 * DEGENERATE_NORM
    for threshold, flagged in ((0.0, False), (0.5 * smallest, False), (2.0 * smallest, True)):
        _, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE, degenerate_norm=DEGENERATE_NORM,
                                     degenerate_singular=threshold)
        assert diag.jacobian_norm[0, 2] > DEGENERATE_NORM
        assert diag.degenerate[0, 2] == flagged, threshold
    mid = points_at(state.points[3:5], np.array([0.5]))[0] + 0.005 * side / np.linalg.norm(side)
    contacts = find_contacts(state, mid[None], R_PHI)
    _, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE, degenerate_singular=1e-3)
    assert contacts.count and not diag.degenerate.any()


def test_degenerate_contact_near_joint_2_is_flagged(robot, data, rng):
    """A contact on link 2 at s ~ 2e-4 (on joint 2's axis, where p2 never moves) has a near-zero contact
    Jacobian: it is flagged degenerate, its row is kept (huge, as the paper's scenario 50) rather than hidden.
    Link 1 touches there too (its end p2, Jacobian exactly 0). A generic contact mid link 4 is not flagged."""
    q = rng.uniform(-np.pi, np.pi, 6)
    state = compute_state(robot, data, q, rng.normal(0.0, 1.0, 6))
    p2, p3 = state.points[1], state.points[2]
    along = (p3 - p2) / np.linalg.norm(p3 - p2)
    side = np.cross(along, rng.normal(size=3))
    side /= np.linalg.norm(side)
    obstacle = p2 + 1e-4 * along + 0.005 * side
    contacts = find_contacts(state, obstacle[None], R_PHI)
    rows, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE, degenerate_norm=DEGENERATE_NORM)
    np.testing.assert_array_equal(contacts.link, [0, 1])
    assert contacts.s[1] == pytest.approx(2e-4, rel=1e-6)
    assert diag.degenerate[0, 1] and diag.degenerate[0, 0]
    assert diag.jacobian_norm[0, 1] < DEGENERATE_NORM
    assert diag.jacobian_norm[0, 0] == 0.0
    assert rows.count == 2
    assert np.linalg.norm(rows.A[1]) > 1e3  # pinv of a near-zero Jacobian: the paper's huge force row

    mid = points_at(state.points[3:5], np.array([0.5]))[0]
    generic = mid + 0.005 * np.cross(state.points[4] - state.points[3], [0.3, -0.2, 0.9]) / np.linalg.norm(
        np.cross(state.points[4] - state.points[3], [0.3, -0.2, 0.9])
    )
    contacts = find_contacts(state, generic[None], R_PHI)
    _, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE, degenerate_norm=DEGENERATE_NORM)
    np.testing.assert_array_equal(contacts.link, [3])
    assert not diag.degenerate.any()
    assert diag.jacobian_norm[0, 3] > 100 * DEGENERATE_NORM


def test_several_links_in_contact_give_one_row_each(robot, data):
    """An obstacle 5 mm from joint 4 touches links 3 and 4: two rows, in contact order, equal to the
    diagnostics' force maps of those links; the other links' diagnostics are NaN / not degenerate."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    contacts = find_contacts(state, np.array([[0.0, -0.005, 1.6]]), R_PHI)
    rows, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE)
    assert rows.count == 2
    np.testing.assert_array_equal(rows.A, diag.force_map[0, [2, 3]])
    np.testing.assert_array_equal(rows.b, [F_SAFE, F_SAFE])
    for link in (0, 1, 4, 5):
        assert np.all(np.isnan(diag.force_map[0, link]))
        assert np.isnan(diag.distance[0, link]) and np.isnan(diag.s[0, link])
        assert not diag.degenerate[0, link]
    forces = diag.force(np.ones(6))
    assert np.all(np.isfinite(forces[0, [2, 3]])) and np.all(np.isnan(forces[0, [0, 1, 4, 5]]))


def test_no_contact_no_rows(robot, data):
    """Without contact there is no row and every diagnostic is NaN (force(tau) too)."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    contacts = find_contacts(state, np.array([[1.0, 1.0, 1.0], [0.0, 0.5, 0.5]]), R_PHI)
    for formulation in ("torque", "acceleration"):
        rows, diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE, formulation)
        assert rows.count == 0 and rows.A.shape == (0, 6) and rows.variable == formulation
        assert diag.force_map.shape == (2, 6, 6)
        assert np.all(np.isnan(diag.force(np.ones(6))))
        assert not diag.degenerate.any()


def test_no_contact_diagnostics_are_one_immutable_instance(robot, data):
    """ContactDiagnostics.none is shared per shape (most steps ask for it), so it must be immutable:
    frozen fields and read-only arrays that cannot be written, resized or made writable again."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    contacts = find_contacts(state, np.array([[1.0, 1.0, 1.0]]), R_PHI)
    diag = contact_force_rows(state, contacts, np.zeros(6), F_SAFE)[1]
    assert diag is ContactDiagnostics.none((1, 6), 6) and diag is not ContactDiagnostics.none((2, 6), 6)
    with pytest.raises(dataclasses.FrozenInstanceError):
        diag.distance = np.zeros((1, 6))
    for field in dataclasses.fields(diag):
        values = getattr(diag, field.name)
        with pytest.raises(ValueError):
            values[...] = 0
        with pytest.raises(ValueError):
            values.resize(0)
        with pytest.raises(ValueError):
            values.flags.writeable = True


# ----------------------------------------------------------------------------- the variants (ContactForce options)


def test_activation_rows_are_present_before_contact(robot, data, rng, safety_context):
    """activation_distance a: a link at r_phi < d < r_phi + a already has its force row, at its nearest
    point (the contact point it will have), while the paper's rows start only at d < r_phi; beyond
    r_phi + a there is no row. Inside r_phi both give the paper's row."""
    act = 0.004
    early = ContactForce(ContactForceConfig(activation_distance=act), F_SAFE, R_PHI)
    paper = ContactForce(ContactForceConfig(), F_SAFE, R_PHI)
    for offset, expected in ((R_PHI + 0.5 * act, 1), (R_PHI + 2.0 * act, 0), (0.5 * R_PHI, 1)):
        state, obstacle = _contact_case(robot, data, rng, np.zeros(6), 3, 0.5, 0.0)
        base = points_at(state.points[3:5], np.array([0.5]))[0]
        side = np.cross(state.points[4] - state.points[3], [1.0, 0.0, 0.0])
        obstacle = base + offset * side / np.linalg.norm(side)
        context = safety_context(state, obstacle)
        rows, values = early.compute(context)
        assert rows.count == values["force_rows"] == expected
        paper_rows, _ = paper.compute(context)
        assert paper_rows.count == (1 if offset < R_PHI else 0)
        if expected:
            # The row at the nearest point: u^T pinv(J^T) with u toward the obstacle, as a contact would have.
            contacts = find_contacts(state, obstacle[None], R_PHI + act)
            reference, _ = contact_force_rows(state, contacts, np.zeros(6), F_SAFE)
            np.testing.assert_allclose(rows.A, reference.A, rtol=1e-12, atol=1e-12)
            np.testing.assert_array_equal(rows.b, [F_SAFE])
        if paper_rows.count:
            np.testing.assert_allclose(rows.A, paper_rows.A, rtol=1e-12, atol=1e-12)


def test_predicted_rows_are_the_papers_at_the_predicted_pose(robot, data, rng, safety_context):
    """pose: predicted gives the paper's rows built at the state one explicit step ahead under the
    predictor's torque (the force checked at k+1 uses that pose); both stacks current then predicted."""
    checked = 0
    for _ in range(20):
        link = int(rng.integers(1, robot.n_links))
        state, obstacle = _contact_case(robot, data, rng, rng.uniform(-np.pi, np.pi, 6), link, 0.5, 0.004)
        tau_ref = rng.normal(0.0, 50.0, 6)
        context = safety_context(state, obstacle, tau_ref=tau_ref)
        ddq = state.mass_matrix_inv @ (tau_ref + context.tau_external - state.gamma)
        then = compute_state(robot, data, state.q + DT * state.dq + 0.5 * DT * DT * ddq, state.dq + DT * ddq)
        reference, _ = contact_force_rows(then, find_contacts(then, obstacle, R_PHI), np.zeros(6), F_SAFE)
        rows, values = ContactForce(ContactForceConfig(pose="predicted"), F_SAFE, R_PHI).compute(context)
        assert rows.count == values["force_rows"] == reference.count
        checked += reference.count > 0
        if reference.count:
            np.testing.assert_allclose(rows.A, reference.A, rtol=1e-9, atol=1e-9)
        both, _ = ContactForce(ContactForceConfig(pose="both"), F_SAFE, R_PHI).compute(context)
        current, _ = ContactForce(ContactForceConfig(), F_SAFE, R_PHI).compute(context)
        np.testing.assert_array_equal(both.A, current.stack(rows).A)
    assert checked >= 10


def test_margin_lowers_the_force_limit(robot, data, rng, safety_context):
    """margin m: the rows hold F <= (1 - m) F_safe."""
    state, obstacle = _contact_case(robot, data, rng, np.zeros(6), 3, 0.5, 0.004)
    rows, _ = ContactForce(ContactForceConfig(margin=0.1), F_SAFE, R_PHI).compute(safety_context(state, obstacle))
    np.testing.assert_allclose(rows.b, [0.9 * F_SAFE], rtol=1e-15)


@pytest.mark.parametrize("solver", ["clarabel", "daqp"])
def test_normal_guard_bounds_the_force_in_every_direction(robot, data, rng, safety_context, solver):
    """normal_guard g: a contact nearer than g to the obstacle's centre gets six rows bounding each world
    component of pinv(J_c^T) tau by F_lim / sqrt(3), so |F| <= F_lim and the force along any normal
    (the next sample's included) stays within F_lim; a contact beyond g keeps its single paper row."""
    from safeqp_cli.config import SolverConfig
    from safeqp_cli.qp import solve, torque_qp

    guard = ContactForce(ContactForceConfig(normal_guard=0.002), F_SAFE, R_PHI)
    kinds = set()
    for offset in (0.001, 0.005):
        for _ in range(8):
            link = int(rng.integers(1, robot.n_links))
            state, obstacle = _contact_case(robot, data, rng, rng.uniform(-np.pi, np.pi, 6), link, 0.5, offset)
            context = safety_context(state, obstacle)
            if context.contacts is None or context.contacts.count != 1:
                continue  # the obstacle touches two links (near a joint): not this test's case
            rows, values = guard.compute(context)
            expected = 6 if context.contacts.distance[0] < 0.002 else 1
            assert rows.count == values["force_rows"] == expected
            kinds.add(expected)
            if expected == 1:
                np.testing.assert_allclose(rows.A, context.contact.force_map[0, [link]], rtol=1e-12, atol=1e-12)
                continue
            tau, status = solve(torque_qp(rng.normal(0.0, 300.0, 6), 0.01, rows), SolverConfig(name=solver))
            assert status.usable
            force = np.linalg.pinv(context.contacts.jacobian[0].T) @ tau
            assert np.linalg.norm(force) <= F_SAFE * (1 + 1e-6)
    assert kinds == {1, 6}


def test_normal_guard_tests_the_distance_to_a_spheres_centre(robot, data, rng):
    """A sphere's normal is well defined at its surface: a contact 1 mm from the surface of a sphere of
    radius 0.1 m (centre 0.101 m from the link's axis) keeps its single row along the normal, whatever the
    2 mm guard; with the centre 1 mm from the axis (deep inside the sphere) the guard's six rows come back.
    whole_force_gap 2 mm gives both contacts the six rows, the first by its surface gap."""
    from safeqp_cli.config import Config
    from safeqp_cli.obstacles import Obstacles
    from safeqp_cli.safety import measure_step

    radius = 0.1  # [m]
    guard = ContactForce(ContactForceConfig(normal_guard=0.002), F_SAFE, R_PHI)
    whole = ContactForce(ContactForceConfig(normal_guard=0.002, whole_force_gap=0.002), F_SAFE, R_PHI)
    whole_only = ContactForce(ContactForceConfig(whole_force_gap=0.002), F_SAFE, R_PHI)
    kinds = set()
    for centre_offset in (radius + 0.001, 0.001):
        for _ in range(6):
            link = int(rng.integers(1, robot.n_links))
            state, centre = _contact_case(robot, data, rng, rng.uniform(-np.pi, np.pi, 6), link, 0.5, centre_offset)
            sphere = Obstacles(centre, None, (radius,), np.array([3.0]), np.array([F_SAFE]), np.array([1e4]),
                               np.zeros(1))
            context = measure_step(state, sphere, Config())
            if context.contacts is None or context.contacts.count != 1:
                continue  # the sphere touches two links (near a joint): not this test's case
            rows, values = guard.compute(context)
            expected = 1 if centre_offset > radius else 6
            assert rows.count == values["force_rows"] == expected
            kinds.add(expected)
            if expected == 1:
                np.testing.assert_allclose(rows.A, context.contact.force_map[0, [link]], rtol=1e-12, atol=1e-12)
            whole_rows, whole_values = whole.compute(context)
            assert whole_rows.count == whole_values["force_rows"] == 6
            if expected == 6:
                np.testing.assert_array_equal(whole_rows.A, rows.A)
            # Without the normal guard the surface gap alone asks for the six rows.
            np.testing.assert_array_equal(whole_only.compute(context)[0].A, whole_rows.A)
    assert kinds == {1, 6}


# ----------------------------------------------------------------------------- capsule links
CAPSULE_FD_TOL = 1e-7  # central differences of body-fixed points (conftest.body_point_jacobian_fd) [m/rad]


def test_capsule_force_row_is_that_of_the_surface_point(capsule_robot, capsule_state, rng, random_wire_point,
                                                       body_point_jacobian_fd):
    """On a capsule the row is u_cphi^T pinv(J_c^T) with J_c = J_v - r [u]x J_w the surface point's Jacobian:
    applied to tau = J^T F, J the finite-difference Jacobian of the body-fixed surface point, it gives u_cphi^T F
    for every F in J's range; the axis point's J_v gives another row (the offset counts)."""
    for _ in range(5):
        state = capsule_state()
        link, point, direction = random_wire_point(state, capsule=True)
        r = state.radii[link]
        contacts = find_contacts(state, (point + (r + 0.5 * R_PHI) * direction)[None], R_PHI)
        rows, diag = contact_force_rows(state, contacts, np.zeros(capsule_robot.nv), F_SAFE)
        (c,) = np.flatnonzero(contacts.link == link)
        axis = points_at(state.points[link : link + 2], contacts.s[c : c + 1])[0]
        u_cphi = -contacts.normal[c]
        fd = body_point_jacobian_fd(capsule_robot, state.q, link, axis + r * u_cphi)
        for _ in range(3):
            force = fd @ rng.normal(0.0, 50.0, capsule_robot.nv)
            # fd's error (CAPSULE_FD_TOL per entry) moves fd^T F by up to 3 CAPSULE_FD_TOL |F|_max per joint, which
            # the row turns into at most |row|_1 times that; plus the projector's rounding (FORCE_TOL).
            tol = (3 * CAPSULE_FD_TOL * np.abs(force).max() * np.abs(rows.A[c]).sum()
                   + FORCE_TOL * (1 + np.abs(force).max()))
            np.testing.assert_allclose(rows.A[c] @ (fd.T @ force), u_cphi @ force, rtol=0, atol=tol)
        axis_row = u_cphi @ np.linalg.pinv(point_jacobian(state.point_jacobians, link, contacts.s[c]).T)
        assert not np.allclose(rows.A[c], axis_row, rtol=1e-6, atol=0)
