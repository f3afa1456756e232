"""geometry.py: point Jacobians of the links, closest points and the approaching point (docs/method.md: Robot and
dynamics, Approaching point), on the paper's wire and on capsule links."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from safeqp_cli.geometry import (
    ZERO_DISTANCE,
    approaching_intervals,
    approaching_point,
    closest_points,
    nearest_on_links,
    nearest_on_segment,
    point_jacobian,
    points_at,
    surface_jacobians,
    wire_nearest,
)
from safeqp_cli.robot import compute_state, wire_points

FD_H = 1e-6  # central-difference step [rad]
FD_TOL = 1e-7  # central differences with h = 1e-6 have O(h^2) truncation error plus ~1e-16/h rounding [m/rad]
WORLD_MIN_ERROR = 1e-2  # the WORLD Jacobian is off by omega x p with |p| ~ 1 m: errors of order 0.1..1 m/rad
RIGID_TOL = 1e-12  # (p_{i+1} - p_i).(v_{i+1} - v_i) = 0 on a rigid link, up to rounding of O(1) products
N_SAMPLES = 20001  # samples of s per link for the brute-force references
LINK_LENGTH = 0.5  # every link [m]: |dp/ds| = 0.5, the Lipschitz constant of the distance in s
SAMPLE_TOL = 1.2 * LINK_LENGTH / (N_SAMPLES - 1)  # optimum lies within one step ds of a sample: error <= L ds
ROUND_TOL = 1e-12  # closed form may not be worse than any sample beyond rounding [m]
N_APPROACH_CASES = 150  # random (state, obstacle) pairs for the approaching-point check


def _point(robot, data, q, link, s):
    p = wire_points(robot, data, q)
    return p[link] + s * (p[link + 1] - p[link])


def _fd_point_jacobian(robot, data, q, link, s):
    columns = []
    for e in np.eye(len(q)):
        plus = _point(robot, data, q + FD_H * e, link, s)
        minus = _point(robot, data, q - FD_H * e, link, s)
        columns.append((plus - minus) / (2 * FD_H))
    return np.column_stack(columns)


def test_point_jacobian_matches_finite_differences(robot, data, rng, random_state):
    """J of p(s) = p_i + s (p_{i+1} - p_i), built from RobotState.point_jacobians, equals central
    differences of p(s) in q at random q and s on every link (and at both ends s = 0, 1);
    point_velocities are J_i dq."""
    for _ in range(6):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        np.testing.assert_allclose(state.point_velocities, state.point_jacobians @ dq, rtol=0, atol=1e-12)
        for link in range(robot.n_links):
            for s in (0.0, float(rng.uniform()), 1.0):
                jac = point_jacobian(state.point_jacobians, link, s)
                fd = _fd_point_jacobian(robot, data, q, link, s)
                np.testing.assert_allclose(jac, fd, rtol=0, atol=FD_TOL, err_msg=f"link {link + 1}, s = {s}")


def test_world_frame_jacobian_fails_the_same_check(robot, data, rng, random_state):
    """Guards the frame convention: the first three rows of Pinocchio's WORLD frame Jacobian are the
    velocity of the point at the world origin, not of the frame origin, and fail the finite-difference
    check on every link that can translate (links 2..6; link 1 stays on the z axis)."""
    model = robot.model
    for _ in range(3):
        q, _ = random_state()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        world = np.array([pin.getFrameJacobian(model, data, f, pin.WORLD)[:3] for f in robot.point_frames])
        for link in range(1, robot.n_links):
            s = float(rng.uniform())
            jac = point_jacobian(world, link, s)
            fd = _fd_point_jacobian(robot, data, q, link, s)
            assert np.abs(jac - fd).max() > WORLD_MIN_ERROR, f"link {link + 1}"


def test_rate_toward_obstacle_is_linear_on_a_rigid_link(robot, data, random_state):
    """(p_{i+1} - p_i).(v_{i+1} - v_i) = 0 on every link of random states: the approach rate
    f(s) = (o - p(s)).v(s) is linear in s, which the closed form relies on."""
    for _ in range(20):
        q, dq = random_state(speed=3.0)
        state = compute_state(robot, data, q, dq)
        edge = np.diff(state.points, axis=0)
        dv = np.diff(state.point_velocities, axis=0)
        np.testing.assert_allclose(np.einsum("ij,ij->i", edge, dv), 0.0, rtol=0, atol=RIGID_TOL)


def _sampled_links(state):
    """p(s), v(s) of every link on a dense grid of s: (L, S, 3) each, and the grid (S,)."""
    s = np.linspace(0.0, 1.0, N_SAMPLES)
    p, v = state.points, state.point_velocities
    pos = p[:-1, None, :] + s[None, :, None] * (p[1:] - p[:-1])[:, None, :]
    vel = v[:-1, None, :] + s[None, :, None] * (v[1:] - v[:-1])[:, None, :]
    return pos, vel, s


def _random_obstacle(rng, state):
    """Half the obstacles anywhere around the robot, half close to a random point of a random link."""
    if rng.uniform() < 0.5:
        return rng.uniform([-2.5, -2.5, -0.5], [2.5, 2.5, 3.0])
    link = rng.integers(0, len(state.points) - 1)
    base = points_at(state.points[link : link + 2], np.array([rng.uniform()]))[0]
    direction = rng.normal(size=3)
    return base + rng.uniform(0.02, 0.4) * direction / np.linalg.norm(direction)


def test_closest_points_match_dense_sampling(robot, data, rng, random_state):
    """closest_points gives, per link, the distance of the nearest sampled point (to the sampling step)."""
    for _ in range(30):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        obstacle = _random_obstacle(rng, state)
        pos, _, _ = _sampled_links(state)
        sampled = np.linalg.norm(obstacle - pos, axis=2).min(axis=1)
        s, dist = closest_points(state.points, obstacle)
        assert np.all((s >= 0) & (s <= 1))
        np.testing.assert_allclose(dist, np.linalg.norm(obstacle - points_at(state.points, s), axis=1),
                                   rtol=0, atol=1e-15)
        assert np.all(dist <= sampled + ROUND_TOL)
        assert np.all(sampled - dist <= SAMPLE_TOL)


def test_approaching_point_matches_dense_sampling(robot, data, rng, random_state):
    """The closed-form approaching point has the distance of the closest sampled point with a positive
    approach rate (o - p(s)).v(s) > 0 over all links (20001 samples per link), for many random states
    and obstacles; the returned point lies on the approaching part (rate >= 0) at the returned distance."""
    found_cases = 0
    for case in range(N_APPROACH_CASES):
        q, dq = random_state(speed=1.5)
        state = compute_state(robot, data, q, dq)
        obstacle = _random_obstacle(rng, state)
        pos, vel, _ = _sampled_links(state)
        rate = np.einsum("lsk,lsk->ls", obstacle - pos, vel)
        dist = np.linalg.norm(obstacle - pos, axis=2)
        sampled = np.where(rate > 0, dist, np.inf).min()

        result = approaching_point(state.points, state.point_velocities, obstacle)
        if result is None:
            assert sampled == np.inf, f"case {case}: closed form found no approaching point, sampling did"
            continue
        found_cases += 1
        link, s, distance, direction = result
        np.testing.assert_allclose(direction,
                                   (obstacle - points_at(state.points[link : link + 2], np.array([s]))[0]) / distance,
                                   atol=ROUND_TOL)
        assert 0 <= link < robot.n_links and 0.0 <= s <= 1.0
        point = points_at(state.points[link : link + 2], np.array([s]))[0]
        velocity = state.point_velocities[link] + s * (state.point_velocities[link + 1] - state.point_velocities[link])
        assert abs(np.linalg.norm(obstacle - point) - distance) <= ROUND_TOL
        assert (obstacle - point) @ velocity >= -1e-12, f"case {case}: returned point moves away"
        assert np.isfinite(sampled), f"case {case}: sampling found no approaching point"
        assert distance <= sampled + ROUND_TOL, f"case {case}: closed form {distance} worse than samples {sampled}"
        assert sampled - distance <= SAMPLE_TOL, f"case {case}: closed form {distance}, samples {sampled}"
    assert found_cases > N_APPROACH_CASES // 2  # the check really exercised the closed form


def test_approaching_intervals_cut_at_the_root(robot, data, rng, random_state):
    """Each link's approaching interval is where the sampled rate is positive: inside it the rate is
    >= 0, outside it <= 0 (up to the rounding of the root)."""
    for _ in range(30):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        obstacle = _random_obstacle(rng, state)
        lower, upper, approaching = approaching_intervals(state.points, state.point_velocities, obstacle)
        pos, vel, s = _sampled_links(state)
        rate = np.einsum("lsk,lsk->ls", obstacle - pos, vel)
        scale = np.abs(rate).max() + 1.0
        for link in range(robot.n_links):
            inside = (s >= lower[link]) & (s <= upper[link]) if approaching[link] else np.zeros_like(s, bool)
            assert np.all(rate[link, inside] >= -1e-12 * scale)
            assert np.all(rate[link, ~inside] <= 1e-12 * scale)


def test_no_approaching_point_at_rest(robot, data, rng, random_state):
    """With dq = 0 nothing approaches: approaching_point returns None."""
    for _ in range(5):
        q, _ = random_state()
        state = compute_state(robot, data, q, np.zeros(6))
        obstacle = _random_obstacle(rng, state)
        assert approaching_point(state.points, state.point_velocities, obstacle) is None


def test_no_approaching_point_when_every_link_moves_away(robot, data):
    """Robot straight up, only joint 2 turning at +1 rad/s about +x: every point above joint 2 moves
    toward -y (and links 1's points are at rest), so an obstacle on the +y side has no approaching
    point; the same obstacle on the -y side has one."""
    dq = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    state = compute_state(robot, data, np.zeros(6), dq)
    assert approaching_point(state.points, state.point_velocities, np.array([0.0, 1.0, 1.5])) is None
    assert approaching_point(state.points, state.point_velocities, np.array([0.0, -1.0, 1.5])) is not None


def _approach_on_every_interval(state, obstacle):
    """The approaching point the general way: nearest_on_segment on each link's approaching interval."""
    lower, upper, approaching = approaching_intervals(state.points, state.point_velocities, obstacle)
    pts, o = state.points.tolist(), obstacle.tolist()
    best = None
    for i in np.flatnonzero(approaching):
        s, distance, offset = nearest_on_segment(pts[i], pts[i + 1], o, float(lower[i]), float(upper[i]))
        if ZERO_DISTANCE < distance and (best is None or distance < best[2]):
            best = (int(i), s, distance, np.array(offset) / distance)
    return best


def test_wire_nearest_is_bitwise_the_general_computation(robot, data, rng, random_state):
    """wire_nearest reuses each whole link's nearest point where both ends approach; its per-link nearest
    points are bitwise nearest_on_links, and its approaching points (and approaching_point's) are bitwise
    those of nearest_on_segment on every approaching interval, direction included. Links at rest (the
    base link) give rates of +-0 and intervals starting at -0: the signs of zeros must match too."""
    compared = 0
    for _ in range(60):
        q, dq = random_state(speed=1.5)
        state = compute_state(robot, data, q, dq)
        obstacles = np.array([_random_obstacle(rng, state) for _ in range(3)])
        result = wire_nearest(state.points, state.point_velocities, obstacles)
        assert len(result.links) == len(result.approaches) == len(obstacles)
        for k, obstacle in enumerate(obstacles):
            assert result.links[k] == nearest_on_links(state.points.tolist(), obstacle.tolist())
            expected = _approach_on_every_interval(state, obstacle)
            for found in (result.approaches[k], approaching_point(state.points, state.point_velocities, obstacle)):
                if expected is None:
                    assert found is None
                    continue
                compared += 1
                link, s, distance, direction = found
                assert (link, s, distance) == expected[:3]
                assert np.copysign(1.0, s) == np.copysign(1.0, expected[1])
                assert direction.tobytes() == expected[3].tobytes()
    assert compared > 100


# ----------------------------------------------------------------------------- capsule links
# On CAPSULE_ROBOTS (conftest): link i is the capsule of radius r_i around p_i -> p_{i+1}; its nearest point
# to o is the surface point c = p(s) + r u facing o, at the signed distance d = |o - p(s)| - r.

CAPSULE_AXIAL = 401  # samples of the surface along the axis
CAPSULE_AROUND = 180  # samples around the axis
CAPSULE_CAP = 46  # samples of the polar angle of each end cap, 0 .. pi/2
N_CAPSULE_CASES = 25  # random (state, obstacle) pairs of the sampling checks
OFFSET_MIN = 1e-4  # [m/rad]: r [u]x J_w is of order r = 4-6 cm per rad; 1e-4 is far below it, 1e3 x FD_TOL above


def _perpendicular(e):
    """A unit vector perpendicular to the unit vector ``e``."""
    other = np.eye(3)[np.argmin(np.abs(e))]
    side = np.cross(e, other)
    return side / np.linalg.norm(side)


def _capsule_surface(a, b, r):
    """Samples of the surface of the capsule of radius ``r`` around a -> b: (points (n, 3), outward unit
    normals (n, 3), covering radius h [m]: every surface point lies within h of a sample).

    The cylinder on an (s, theta) grid and each end's outer hemisphere on a (polar, azimuth) grid: a grid
    cell's points lie within half its diagonal (in arc lengths, which bound the chords) of a corner. A wire
    link (r = 0) is sampled along its axis, with no normal (zeros).
    """
    axis = b - a
    length = np.linalg.norm(axis)
    s = np.linspace(0.0, 1.0, CAPSULE_AXIAL)
    if r == 0:
        return a + s[:, None] * axis, np.zeros((len(s), 3)), 0.5 * length / (CAPSULE_AXIAL - 1)
    e = axis / length
    e1 = _perpendicular(e)
    e2 = np.cross(e, e1)
    theta = np.linspace(0.0, 2 * np.pi, CAPSULE_AROUND, endpoint=False)
    ring = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2  # (A, 3)
    phi = np.linspace(0.0, np.pi / 2, CAPSULE_CAP)
    normals = [np.broadcast_to(ring, (len(s),) + ring.shape).reshape(-1, 3)]
    points = [(a + s[:, None, None] * axis + r * ring[None]).reshape(-1, 3)]
    for end, sign in ((b, 1.0), (a, -1.0)):
        cap = (sign * np.cos(phi)[:, None, None] * e + np.sin(phi)[:, None, None] * ring[None]).reshape(-1, 3)
        normals.append(cap)
        points.append(end + r * cap)
    h = 0.5 * max(np.hypot(length / (CAPSULE_AXIAL - 1), r * theta[1]), r * np.hypot(phi[1], theta[1]))
    return np.vstack(points), np.vstack(normals), h


def _obstacle_near_a_capsule(rng, state):
    """Half anywhere around the robot; half near a random axis point, from inside its capsule (0.2 r) to 0.3 m out."""
    if rng.uniform() < 0.5:
        return rng.uniform([-2.5, -2.5, -0.5], [2.5, 2.5, 3.0])
    link = int(rng.integers(0, len(state.points) - 1))
    base = points_at(state.points[link : link + 2], np.array([rng.uniform()]))[0]
    direction = rng.normal(size=3)
    r = state.radii[link]
    return base + rng.uniform(0.2 * r, r + 0.3) * direction / np.linalg.norm(direction)


def test_capsule_distances_match_a_sampling_of_the_capsule_surface(capsule_state, rng):
    """closest_points on capsules: per link, |d| is the distance from o to the nearest sample of the capsule's
    surface (to the grid's covering radius), negative exactly when o is inside (behind the nearest sample's
    outward normal); the surface point c = p(s) + r u lies at r from the axis and at |d| from o."""
    inside = 0
    for _ in range(N_CAPSULE_CASES):
        state = capsule_state()
        obstacle = _obstacle_near_a_capsule(rng, state)
        s, distance = closest_points(state.points, obstacle, state.radii)
        nearest = nearest_on_links(state.points.tolist(), obstacle.tolist(), state.radii)
        for link, r in enumerate(state.radii):
            a, b = state.points[link], state.points[link + 1]
            samples, normals, cover = _capsule_surface(a, b, r)
            gaps = np.linalg.norm(obstacle - samples, axis=1)
            best = int(np.argmin(gaps))
            assert -ROUND_TOL <= gaps[best] - abs(distance[link]) <= cover + ROUND_TOL, f"link {link + 1}"
            if r > 0 and gaps[best] > cover:  # the side is the sample's only where o is not within the grid's cover
                assert (distance[link] < 0) == ((obstacle - samples[best]) @ normals[best] < 0), f"link {link + 1}"
                inside += distance[link] < 0
            point = a + s[link] * (b - a)
            surface = obstacle - np.array(nearest[link][2])  # c = o - (o - c)
            np.testing.assert_allclose(np.linalg.norm(surface - point), r, rtol=0, atol=ROUND_TOL)
            np.testing.assert_allclose(np.linalg.norm(obstacle - surface), abs(distance[link]), rtol=0, atol=ROUND_TOL)
    assert inside > 0  # obstacles inside a capsule were checked too


def test_surface_point_jacobian_matches_finite_differences(capsule_robot, capsule_state, rng, body_point_jacobian_fd):
    """J_c = J_v - r [u]x J_w (geometry.surface_jacobians, J_w from RobotState.angular_jacobians) is the
    Jacobian of the surface point c = p(s) + r u held fixed in its link's body, by central differences, on
    every link at random s and u; on a capsule it differs from the axis point's J_v (the offset counts)."""
    for _ in range(4):
        state = capsule_state()
        for link, r in enumerate(state.radii):
            s, u = float(rng.uniform()), rng.normal(size=3)
            u /= np.linalg.norm(u)
            axis = point_jacobian(state.point_jacobians, link, s)
            surface = surface_jacobians(axis[None], np.array([link]), u[None], state.radii, state.angular_jacobians)[0]
            point = points_at(state.points[link : link + 2], np.array([s]))[0] + r * u
            fd = body_point_jacobian_fd(capsule_robot, state.q, link, point)
            np.testing.assert_allclose(surface, fd, rtol=0, atol=FD_TOL, err_msg=f"link {link + 1}")
            if r > 0:
                assert np.abs(axis - fd).max() > OFFSET_MIN, f"link {link + 1}"
            else:
                assert surface.tobytes() == axis.tobytes()


def test_surface_point_approaches_at_its_axis_points_rate(capsule_robot, capsule_state, rng, body_point_jacobian_fd):
    """u . (omega x r u) = 0: the surface point facing o moves toward o at u^T J_v dq, its axis point's rate
    (finite differences of the body-fixed surface point), so the approaching intervals and J_ap = u^T J_v are
    the wire's; the closed-form u^T J_c equals u^T J_v to rounding."""
    for _ in range(4):
        state = capsule_state(speed=2.0)
        for link, r in enumerate(state.radii):
            s, u = float(rng.uniform()), rng.normal(size=3)
            u /= np.linalg.norm(u)
            axis = point_jacobian(state.point_jacobians, link, s)
            point = points_at(state.points[link : link + 2], np.array([s]))[0] + r * u
            fd = body_point_jacobian_fd(capsule_robot, state.q, link, point)
            np.testing.assert_allclose(u @ fd @ state.dq, u @ axis @ state.dq, rtol=0,
                                       atol=FD_TOL * np.abs(state.dq).sum())
            surface = surface_jacobians(axis[None], np.array([link]), u[None], state.radii, state.angular_jacobians)[0]
            np.testing.assert_allclose(u @ surface, u @ axis, rtol=0, atol=ROUND_TOL)


def test_capsule_approaching_point_matches_dense_sampling(capsule_state, rng):
    """On capsules the approaching point is the approaching axis sample (rate (o - p(s)).v(s) > 0, the surface
    point's by the test above) of smallest surface distance |o - p(s)| - r over all links; its direction is
    (o - p(s)) / |o - p(s)| and its distance |o - p(s)| - r."""
    found = 0
    for case in range(N_CAPSULE_CASES * 2):
        state = capsule_state(speed=1.5)
        obstacle = _obstacle_near_a_capsule(rng, state)
        pos, vel, _ = _sampled_links(state)
        rate = np.einsum("lsk,lsk->ls", obstacle - pos, vel)
        dist = np.linalg.norm(obstacle - pos, axis=2) - np.array(state.radii)[:, None]
        sampled = np.where(rate > 0, dist, np.inf).min()
        result = approaching_point(state.points, state.point_velocities, obstacle, state.radii)
        if result is None:
            assert sampled == np.inf, f"case {case}"
            continue
        found += 1
        link, s, distance, direction = result
        gap = obstacle - points_at(state.points[link : link + 2], np.array([s]))[0]
        np.testing.assert_allclose(direction, gap / np.linalg.norm(gap), rtol=0, atol=ROUND_TOL)
        assert abs(np.linalg.norm(gap) - state.radii[link] - distance) <= ROUND_TOL
        length = np.linalg.norm(np.diff(state.points, axis=0), axis=1).max()
        assert -ROUND_TOL <= sampled - distance <= 1.2 * length / (N_SAMPLES - 1), f"case {case}"
    assert found > N_CAPSULE_CASES // 2


def test_zero_radii_give_the_wires_floats_bitwise(robot, data, rng, random_state):
    """The capsule arithmetic with every radius 0 gives the wire's nearest points and approaching points bit for
    bit (d / d_axis = 1 exactly): radius 0 is today's wire."""
    zeros = (0.0,) * robot.n_links
    for _ in range(30):
        q, dq = random_state(speed=1.5)
        state = compute_state(robot, data, q, dq)
        obstacles = np.array([_random_obstacle(rng, state) for _ in range(2)])
        wire = wire_nearest(state.points, state.point_velocities, obstacles)
        capsule = wire_nearest(state.points, state.point_velocities, obstacles, radii=zeros)
        assert capsule.links == wire.links and capsule.candidates == wire.candidates
        for a, b in zip(capsule.approaches, wire.approaches):
            assert (a is None) == (b is None)
            if a is not None:
                assert a[:3] == b[:3] and a.direction.tobytes() == b.direction.tobytes()
