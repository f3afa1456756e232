"""robot.py: the paper's robot model, its dynamics terms and wire points (docs/method.md, Robot and dynamics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from safeqp_cli.config import DEFAULT_URDF, RobotConfig
from safeqp_cli.robot import (
    RobotModelError,
    compute_state,
    end_effector_position,
    end_point_terms,
    forward_dynamics,
    load_robot,
    pose_state,
    wire_points,
)

#: Random states per dynamics cross-check.
N_STATES = 25
DYN_RTOL = 1e-9  # ABA, CRBA and computeMinverse are exact recursions; only rounding (~1e-13 relative) separates them
DYN_ATOL = 1e-9  # absolute floor for entries that are zero up to rounding [N m, kg m^2, rad/s^2]
HAND_TOL = 1e-12  # hand formulas at q = 0 involve a few products of decimal inputs: rounding only
ENERGY_TOL = 1e-9  # 0.5 dq^T M dq vs Pinocchio's kinetic energy, both sums of ~100 terms of size <= 1e3 J
FD_H = 1e-6  # central-difference step [rad]
FD_TOL = 1e-7  # central differences with h = 1e-6: O(h^2) truncation plus ~1e-16/h rounding on O(1) values
DRIFT_SHARE = 0.1  # first-order scheme, dt = 2 ms, ~1 rad/s swing: drift measured ~5% of peak kinetic energy
DRIFT_RATIO = 2.5  # dt / 4 gives ~4x less drift for a first-order scheme; 2.5 leaves margin for the trajectory change

LINK_MASS = 5.0  # docs/method.md, Robot and dynamics [kg]
COM_OFFSET = 0.25  # along each link's z [m]
I_XX = 0.1073  # about the COM [kg m^2]
I_ZZ = 0.0063
JOINT_HEIGHTS = 0.1 + 0.5 * np.arange(6)  # joint j at q = 0 [m]
AXES = ("z", "x", "z", "x", "z", "x")


def test_model_matches_spec(robot):
    """The URDF is the paper's Appendix E robot: 6 revolute joints, axes z,x,z,x,z,x, 5 kg links,
    COM 0.25 m along z, inertia diag(0.1073, 0.1073, 0.0063), gravity -9.81 z."""
    model = robot.model
    assert model.nq == model.nv == 6
    assert robot.n_links == 6
    assert robot.point_names == ("link01", "link02", "link03", "link04", "link05", "link06", "endeffector")
    for j in range(1, 7):
        inertia = model.inertias[j]
        assert inertia.mass == LINK_MASS
        np.testing.assert_array_equal(inertia.lever, [0.0, 0.0, COM_OFFSET])
        np.testing.assert_allclose(inertia.inertia, np.diag([I_XX, I_XX, I_ZZ]), rtol=0, atol=HAND_TOL)
        assert model.joints[j].shortname() == f"JointModelR{AXES[j - 1].upper()}"
    np.testing.assert_array_equal(model.gravity.linear, [0.0, 0.0, -9.81])
    np.testing.assert_array_equal(robot.viscous, [0.24150, 0.37328] * 3)
    np.testing.assert_array_equal(robot.coulomb, [0.31909, 0.18130] * 3)


def test_wire_points_straight_and_bent(robot, data):
    """Wire points at q = 0 lie on the z axis 0.5 m apart from 0.1 m; with joint 2 at +pi/2 the
    links 2..6 point along -y (rotation about +x), so the frame convention of the points is right."""
    points = wire_points(robot, data, np.zeros(6))
    expected = np.column_stack([np.zeros(7), np.zeros(7), 0.1 + 0.5 * np.arange(7)])
    np.testing.assert_allclose(points, expected, rtol=0, atol=HAND_TOL)

    q = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])
    points = wire_points(robot, data, q)
    expected = np.array([[0, 0, 0.1], [0, 0, 0.6]] + [[0, -0.5 * i, 0.6] for i in range(1, 6)])
    np.testing.assert_allclose(points, expected, rtol=0, atol=HAND_TOL)
    np.testing.assert_allclose(end_effector_position(robot, data, q), expected[-1], rtol=0, atol=HAND_TOL)


def _hand_mass_matrix_at_zero() -> np.ndarray:
    """M(0) from docs/method.md, Robot and dynamics by hand: the robot is straight up, so z joints couple only through
    I_zz and x joints through I_xx plus the parallel-axis terms m (z_c - z_a)(z_c - z_b)."""
    m = np.zeros((6, 6))
    com = JOINT_HEIGHTS + COM_OFFSET
    for a in range(6):
        for b in range(6):
            if AXES[a] != AXES[b]:
                continue
            for link in range(max(a, b), 6):
                if AXES[a] == "z":
                    m[a, b] += I_ZZ
                else:
                    m[a, b] += I_XX + LINK_MASS * (com[link] - JOINT_HEIGHTS[a]) * (com[link] - JOINT_HEIGHTS[b])
    return m


def test_mass_matrix_and_gravity_by_hand(robot, data):
    """M(0) equals the hand-computed mass matrix; g at joint 2 = +pi/2 is the hand-computed
    moment of the horizontal links, g = dV/dq = -m g0 (sum of lever arms) for joints 2, 4, 6."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(state.mass_matrix, _hand_mass_matrix_at_zero(), rtol=0, atol=HAND_TOL)
    np.testing.assert_allclose(state.gravity, np.zeros(6), rtol=0, atol=HAND_TOL)

    q = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])
    state = compute_state(robot, data, q, np.zeros(6))
    g0 = 9.81
    expected = np.array(
        [0.0, -LINK_MASS * g0 * (0.25 + 0.75 + 1.25 + 1.75 + 2.25), 0.0,
         -LINK_MASS * g0 * (0.25 + 0.75 + 1.25), 0.0, -LINK_MASS * g0 * 0.25]
    )
    np.testing.assert_allclose(state.gravity, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(state.nonlinear, expected, rtol=0, atol=1e-10)  # dq = 0: nle = g


def test_dynamics_cross_check_random_states(robot, data, rng, random_state):
    """On seeded random states: aba(q, dq, tau) = M^-1 (tau - nle) with the state's M^-1 and nle;
    M is exactly symmetric, positive definite, the inverse of M^-1; nle = rnea(q, dq, 0), g = rnea(q, 0, 0);
    M's columns equal rnea(q, 0, e_j) - g (independent of crba); 0.5 dq^T M dq is Pinocchio's kinetic energy."""
    model = robot.model
    ref = model.createData()
    for _ in range(N_STATES):
        q, dq = random_state(speed=2.0)
        tau = rng.normal(0.0, 50.0, 6)
        state = compute_state(robot, data, q, dq)
        m, minv = state.mass_matrix, state.mass_matrix_inv

        ddq_aba = pin.aba(model, ref, q, dq, tau)
        np.testing.assert_allclose(minv @ (tau - state.nonlinear), ddq_aba, rtol=DYN_RTOL, atol=DYN_ATOL)

        np.testing.assert_array_equal(m, m.T)
        np.testing.assert_array_equal(minv, minv.T)
        assert np.linalg.eigvalsh(m).min() > 0
        np.linalg.cholesky(m)
        np.testing.assert_allclose(minv @ m, np.eye(6), rtol=0, atol=1e-9)

        g = pin.rnea(model, ref, q, np.zeros(6), np.zeros(6))
        np.testing.assert_allclose(state.nonlinear, pin.rnea(model, ref, q, dq, np.zeros(6)),
                                   rtol=DYN_RTOL, atol=DYN_ATOL)
        np.testing.assert_allclose(state.gravity, g, rtol=DYN_RTOL, atol=DYN_ATOL)
        columns = np.column_stack([pin.rnea(model, ref, q, np.zeros(6), e) - g for e in np.eye(6)])
        np.testing.assert_allclose(m, columns, rtol=DYN_RTOL, atol=DYN_ATOL)

        kinetic = pin.computeKineticEnergy(model, ref, q, dq)
        assert abs(0.5 * dq @ m @ dq - kinetic) <= ENERGY_TOL * max(1.0, kinetic)


def test_friction_per_joint(robot, data):
    """tau_D = D_v dq + D_s sign(dq) with the z-joint values on joints 1,3,5 and the x-joint
    values on 2,4,6 (eq. 29-31); a joint at rest has no Coulomb term; gamma = nle + tau_D."""
    dq = np.array([1.0, -2.0, 0.0, 0.5, -0.25, 3.0])
    expected = np.array(
        [0.24150 * 1.0 + 0.31909, 0.37328 * -2.0 - 0.18130, 0.0,
         0.37328 * 0.5 + 0.18130, 0.24150 * -0.25 - 0.31909, 0.37328 * 3.0 + 0.18130]
    )
    state = compute_state(robot, data, np.zeros(6), dq)
    np.testing.assert_allclose(state.friction, expected, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(state.gamma, state.nonlinear + state.friction)


def test_end_effector_angular_jacobian_finite_differences(robot, data, random_state):
    """ee_angular_jacobian dq is the end-effector's angular velocity in world axes
    (central differences of its orientation), used by the paper-code spring option."""
    fid = robot.point_frames[-1]
    for _ in range(5):
        q, dq = random_state()
        state = compute_state(robot, data, q, dq)
        pin.framesForwardKinematics(robot.model, data, q + FD_H * dq)
        r_plus = data.oMf[fid].rotation.copy()
        pin.framesForwardKinematics(robot.model, data, q - FD_H * dq)
        r_minus = data.oMf[fid].rotation.copy()
        omega = pin.log3(r_plus @ r_minus.T) / (2 * FD_H)
        np.testing.assert_allclose(state.ee_angular_jacobian @ dq, omega, rtol=0, atol=FD_TOL)


def test_energy_drift_of_passive_robot_shrinks_with_dt(frictionless_robot):
    """Passive robot (tau = 0, no friction, no contact) stepped with the paper's scheme (docs/method.md, time stepping)
    for 1 s: the total energy (Pinocchio kinetic + potential) drifts little and the drift shrinks
    with dt, as a first-order scheme on consistent dynamics must. Wrong M or nle (sign of gravity,
    missing Coriolis) would give an O(1) drift that does not shrink.

    The start is seeded-random around the hanging pose (joint 2 at pi): from a uniformly random pose
    the robot falls at >30 rad/s and a first-order scheme at dt = 2 ms drifts by about the whole
    kinetic energy, which says nothing about the dynamics.
    """
    robot = frictionless_robot
    data = robot.create_data()
    model = robot.model
    rng = np.random.default_rng(3)
    q0 = np.array([0.0, np.pi, 0.0, 0.0, 0.0, 0.0]) + rng.uniform(-0.5, 0.5, 6)
    dq0 = rng.normal(0.0, 0.5, 6)

    def energy(q, dq):
        return pin.computeKineticEnergy(model, data, q, dq) + pin.computePotentialEnergy(model, data, q)

    def max_drift(dt: float) -> tuple[float, float]:
        q, dq = q0.copy(), dq0.copy()
        e0 = energy(q, dq)
        drift, kinetic_peak = 0.0, 0.0
        for _ in range(int(round(1.0 / dt))):
            state = compute_state(robot, data, q, dq)
            np.testing.assert_array_equal(state.friction, np.zeros(6))
            ddq = state.mass_matrix_inv @ (np.zeros(6) - state.gamma)
            q, dq = q + dt * dq + 0.5 * dt * dt * ddq, dq + dt * ddq
            drift = max(drift, abs(energy(q, dq) - e0))
            kinetic_peak = max(kinetic_peak, pin.computeKineticEnergy(model, data, q, dq))
        return drift, kinetic_peak

    coarse, kinetic_peak = max_drift(2e-3)
    fine, _ = max_drift(5e-4)
    assert kinetic_peak > 5.0  # the robot really moves (several J of kinetic energy)
    assert coarse < DRIFT_SHARE * kinetic_peak
    assert fine < coarse / DRIFT_RATIO



def test_unknown_point_frame_is_rejected():
    """A wire point naming a frame the URDF lacks is an error naming the frame (getFrameId would
    silently return an out-of-range id)."""
    cfg = RobotConfig(points=("link01", "no_such_frame"))
    with pytest.raises(RobotModelError, match="no_such_frame"):
        load_robot(cfg)


def test_forward_dynamics_and_end_point_terms(robot, data, rng, random_state):
    """forward_dynamics solves M ddq = tau - C dq - g (checked through M and nle of compute_state);
    end_point_terms gives the end point, its LOCAL_WORLD_ALIGNED Jacobian and g as compute_state does."""
    for _ in range(N_STATES):
        q, dq = random_state(speed=2.0)
        tau = rng.normal(0.0, 50.0, 6)
        state = compute_state(robot, data, q, dq)
        position, jacobian, gravity = end_point_terms(robot, data, q)
        np.testing.assert_allclose(position, state.points[-1], rtol=0, atol=HAND_TOL)
        np.testing.assert_allclose(jacobian[:3], state.point_jacobians[-1], rtol=0, atol=HAND_TOL)
        np.testing.assert_allclose(jacobian[3:], state.ee_angular_jacobian, rtol=0, atol=HAND_TOL)
        np.testing.assert_allclose(gravity, state.gravity, rtol=DYN_RTOL, atol=DYN_ATOL)
        ddq = forward_dynamics(robot, data, q, dq, tau)
        np.testing.assert_allclose(state.mass_matrix @ ddq + state.nonlinear, tau, rtol=DYN_RTOL, atol=DYN_ATOL)


def test_pose_state_is_compute_states_kinematics(robot, data, random_state):
    """robot.pose_state (the predicted pose of the safety rows): the wire points, point Jacobians and
    velocities and M^-1 of compute_state, from cheaper Pinocchio passes; the dynamics terms it skips are NaN."""
    for _ in range(5):
        q, dq = random_state(speed=2.0)
        full, pose = compute_state(robot, data, q, dq), pose_state(robot, data, q, dq)
        for name in ("points", "point_jacobians", "point_velocities", "mass_matrix_inv", "ee_angular_jacobian"):
            np.testing.assert_allclose(getattr(pose, name), getattr(full, name), rtol=0, atol=1e-12, err_msg=name)
        for name in ("mass_matrix", "nonlinear", "gravity", "friction"):
            assert np.isnan(getattr(pose, name)).all(), name


def test_a_robot_built_from_its_stored_urdf_text_is_the_same_robot(tmp_path, data, random_state):
    """load_robot(cfg, urdf=text) of the text a model was read from (what run files store) gives the same
    model, whatever is at robot.urdf now; a text that is not XML names the path as stored."""
    from_file = load_robot(RobotConfig())
    assert from_file.urdf == Path(DEFAULT_URDF).read_text()
    gone = RobotConfig(urdf=tmp_path / "gone" / "myrobot.urdf")
    with pytest.raises(RobotModelError, match="URDF file not found"):
        load_robot(gone)
    from_text = load_robot(gone, urdf=from_file.urdf)
    assert from_text.urdf == from_file.urdf and from_text.point_names == from_file.point_names
    q, dq = random_state()
    a, b = compute_state(from_file, data, q, dq), compute_state(from_text, from_text.create_data(), q, dq)
    # The same URDF read twice: the same arithmetic, bit for bit.
    assert a.mass_matrix.tobytes() == b.mass_matrix.tobytes() and a.points.tobytes() == b.points.tobytes()
    with pytest.raises(RobotModelError, match=r"myrobot.urdf \(as stored\): not a readable XML file"):
        load_robot(gone, urdf="<robot")


@pytest.mark.parametrize("encoding", ["ISO-8859-1", "UTF-16", "utf-8-sig"])
def test_a_urdf_is_read_in_the_encoding_xml_gives_it_and_stored_as_its_text(tmp_path, encoding):
    """A URDF in the encoding of its XML declaration (UTF-16 by its byte-order mark; a UTF-8 mark is not
    text) gives the paper robot and RobotModel.urdf its text; CRLF line ends are kept, so a UTF-8 file's
    bytes are its text's."""
    text = Path(DEFAULT_URDF).read_text().replace("<robot", "<!-- caf\u00e9 -->\n<robot", 1)
    declared = text.replace('<?xml version="1.0"?>', f'<?xml version="1.0" encoding="{encoding}"?>'
                            if encoding != "utf-8-sig" else '<?xml version="1.0"?>')
    assert declared != text or encoding == "utf-8-sig"
    path = tmp_path / "r.urdf"
    path.write_bytes(declared.encode(encoding))
    robot = load_robot(RobotConfig(urdf=path))
    assert robot.urdf == declared and robot.nv == 6
    path.write_bytes(text.replace("\n", "\r\n").encode())
    assert load_robot(RobotConfig(urdf=path)).urdf.encode() == path.read_bytes()
    path.write_bytes(text.encode("ISO-8859-1"))  # not UTF-8, and no declaration says what it is
    with pytest.raises(RobotModelError, match="not a readable XML file .not utf-8 text"):
        load_robot(RobotConfig(urdf=path))


def test_torque_limits_come_from_the_urdf_unless_the_config_gives_them(tmp_path):
    """robot.torque_limit: null -> the URDF's effort limits; a scalar -> every joint; a list -> per joint."""
    assert load_robot(RobotConfig()).torque_limit.tolist() == [320.0] * 6  # urdf/myrobot.urdf's efforts
    assert load_robot(RobotConfig(torque_limit=100.0)).torque_limit.tolist() == [100.0] * 6
    per_joint = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert load_robot(RobotConfig(torque_limit=per_joint)).torque_limit.tolist() == list(per_joint)
    with pytest.raises(RobotModelError, match="robot.torque_limit: 2 values given, but .* has 6 joints"):
        load_robot(RobotConfig(torque_limit=(1.0, 2.0)))
    text = Path(DEFAULT_URDF).read_text().replace('effort="320"', 'effort="0"', 1)
    (tmp_path / "r.urdf").write_text(text)
    with pytest.raises(RobotModelError, match="no positive effort limit for joint.*joint01"):
        load_robot(RobotConfig(urdf=tmp_path / "r.urdf"))
    assert load_robot(RobotConfig(urdf=tmp_path / "r.urdf", torque_limit=50.0)).torque_limit.tolist() == [50.0] * 6


def test_locked_joints_leave_the_model_and_keep_their_frames(tmp_path):
    """robot.locked_joints: the joint is out of q (nq, nv and the torque limits shrink), the frames stay and sit
    where the full model puts them with the joint at its locked value; unknown names and values out of limits
    are refused."""
    locked = load_robot(RobotConfig(locked_joints={"joint03": 0.7}, friction={"viscous": (0.0,) * 5,
                                                                              "coulomb": (0.0,) * 5}))
    full = load_robot(RobotConfig())
    assert locked.nv == locked.model.nq == 5 and locked.torque_limit.tolist() == [320.0] * 5
    assert "joint03" not in list(locked.model.names)
    q_full = np.array([0.1, -0.4, 0.7, 0.3, -0.2, 0.5])
    np.testing.assert_allclose(wire_points(locked, locked.create_data(), np.delete(q_full, 2)),
                               wire_points(full, full.create_data(), q_full), rtol=0, atol=1e-12)
    with pytest.raises(RobotModelError, match="joint 'nope' is not in .*joint01"):
        load_robot(RobotConfig(locked_joints={"nope": 0.0}))
    # The default friction is the paper arm's six joints: the message says so, not that six were given.
    with pytest.raises(RobotModelError, match=r"friction.viscous: the default's 6 values \(the paper arm's\) "
                                              r"apply, but .* has 5 joints once robot.locked_joints are locked"):
        load_robot(RobotConfig(locked_joints={"joint03": 0.7}))
    text = Path(DEFAULT_URDF).read_text().replace('lower="-1000" upper="1000"', 'lower="-1" upper="1"', 1)
    (tmp_path / "r.urdf").write_text(text)
    with pytest.raises(RobotModelError, match="joint01 = 2 is outside its limits"):
        load_robot(RobotConfig(urdf=tmp_path / "r.urdf", locked_joints={"joint01": 2.0}))


def test_a_continuous_joint_is_its_angle_and_integrates_past_pi(tmp_path):
    """A continuous joint reads as a revolute joint without limits: one coordinate, the same dynamics and
    traces as the revolute joint, and its angle integrates past pi without a wrap (q + dt dq + dt^2/2 ddq is
    pin.integrate for a one-coordinate joint)."""
    from safeqp_cli import Config, Scenario, simulate
    from safeqp_cli.config import SimulationConfig

    text = Path(DEFAULT_URDF).read_text()
    start = text.index('<joint name="joint01" type="revolute">')
    head, tail = text[:start], text[start:]
    tail = tail.replace('type="revolute"', 'type="continuous"', 1).replace('lower="-1000" upper="1000" ', "", 1)
    (tmp_path / "continuous.urdf").write_text(head + tail)
    config = Config(simulation=SimulationConfig(duration=1.0))
    continuous = load_robot(RobotConfig(urdf=tmp_path / "continuous.urdf"))
    revolute = load_robot(config.robot)
    assert continuous.model.nq == continuous.nv == 6 and continuous.model.upperPositionLimit[0] >= 1e9
    q0 = np.array([3.0, 0.9, -0.6, 1.1, 0.3, -0.4])  # joint 1 near +pi, the goal a quarter turn further on
    ee = end_effector_position(revolute, revolute.create_data(), q0)
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    goal = np.array([*(turn @ ee[:2]), ee[2]])
    runs = [simulate(config, Scenario(q0, goal), with_constraints=False, robot=r) for r in (continuous, revolute)]
    assert runs[0].q.tobytes() == runs[1].q.tobytes()
    assert runs[0].q[:, 0].max() > np.pi + 0.1  # past pi, no wrap to -pi


def test_joints_of_several_coordinates_are_refused(tmp_path):
    text = Path(DEFAULT_URDF).read_text().replace('type="revolute"', 'type="floating"', 1)
    (tmp_path / "floating.urdf").write_text(text)
    with pytest.raises(RobotModelError, match="joint 'joint01' is floating; safeqp simulates fixed-base arms"):
        load_robot(RobotConfig(urdf=tmp_path / "floating.urdf"))


# ----------------------------------------------------------------------------- links and capsules


def test_each_link_of_the_paper_robot_is_fixed_in_its_own_body(robot):
    """Every link p_i -> p_i+1 passes the one-body check (a child joint's origin is fixed in its parent's
    body) and is carried by p_i's body; radii default to 0 (the wire) and need no angular Jacobians."""
    assert robot.link_body_points.tolist() == [0, 1, 2, 3, 4, 5]
    assert robot.radii == (0.0,) * 6 and not robot.capsules
    state = compute_state(robot, robot.create_data(), np.zeros(6), np.zeros(6))
    assert state.radii is None and state.angular_jacobians is None
    assert load_robot(RobotConfig(radii=0.05)).radii == (0.05,) * 6


def test_a_link_across_two_bodies_is_refused():
    """link01 -> link03 spans joint 2: neither end is fixed in the other's body. The error names the key,
    both frames and the reason."""
    with pytest.raises(RobotModelError, match=r"robot\.points: link 1 \(frame 'link01' -> frame 'link03'.*"
                                              r"is not fixed in one body.*joint01.*joint03"):
        load_robot(RobotConfig(points=("link01", "link03")))


def test_a_zero_length_link_is_refused():
    """Pinocchio's frame of joint 2 and the body frame link02 share their origin: a link between them has
    no length; so has a frame listed twice."""
    for points, link in ((("link01", "joint02", "link02"), "link 2 (frame 'joint02' -> frame 'link02'"),
                         (("link01", "link01"), "link 1 (frame 'link01' -> frame 'link01'")):
        with pytest.raises(RobotModelError, match=r"robot\.points: " + link.replace("(", r"\(") + ".*zero length"):
            load_robot(RobotConfig(points=points))


def test_links_listed_tip_to_base_are_carried_by_the_same_bodies(robot):
    """A segment on a joint's axis (links 2 and 4 lie on the axes of joints 3 and 5) is fixed in the bodies on
    both sides; the one nearer the base carries it, so the points listed from the tip down give each link the
    body it has listed from the base up (a URDF link's geometry runs from its joint to its children's)."""
    def carriers(model):
        return [model.model.frames[model.point_frames[p]].parentJoint for p in model.link_body_points]

    reverse = load_robot(RobotConfig(points=tuple(reversed(robot.point_names))))
    assert carriers(robot) == [1, 2, 3, 4, 5, 6]
    assert carriers(reverse) == [6, 5, 4, 3, 2, 1]


def test_capsule_angular_jacobians_finite_differences(capsule_robot, capsule_state):
    """RobotState.angular_jacobians[i] dq is the angular velocity of the body carrying link i (central
    differences of its frame's orientation), in world axes; pose_state gives compute_state's."""
    model, data = capsule_robot.model, capsule_robot.create_data()
    for _ in range(3):
        state = capsule_state()
        assert state.radii == capsule_robot.radii
        for link in range(capsule_robot.n_links):
            frame = capsule_robot.point_frames[capsule_robot.link_body_points[link]]
            rotations = []
            for sign in (1.0, -1.0):
                pin.framesForwardKinematics(model, data, state.q + sign * FD_H * state.dq)
                rotations.append(data.oMf[frame].rotation.copy())
            omega = pin.log3(rotations[0] @ rotations[1].T) / (2 * FD_H)
            np.testing.assert_allclose(state.angular_jacobians[link] @ state.dq, omega, rtol=0, atol=FD_TOL)
        pose = pose_state(capsule_robot, data, state.q, state.dq)
        assert pose.radii == state.radii
        np.testing.assert_allclose(pose.angular_jacobians, state.angular_jacobians, rtol=0, atol=1e-12)


def test_a_ur5_link_across_two_bodies_is_refused():
    """On the UR5 preset: shoulder_link -> forearm_link spans the shoulder-lift joint, which moves the forearm's
    origin in the shoulder's body and the shoulder's in the forearm's."""
    from safeqp_cli import load_config

    config = load_config(Path(__file__).resolve().parent.parent / "configs" / "ur5.yaml")
    points = ("shoulder_link", "forearm_link", "wrist_1_link")
    with pytest.raises(RobotModelError, match=r"robot\.points: link 1 \(frame 'shoulder_link' -> frame 'forearm_link'"
                                              r".*is not fixed in one body"):
        load_robot(config.robot.model_copy(update={"points": points, "radii": 0.0}))


def test_compute_state_of_a_state_of_another_size_says_so(robot, data):
    with pytest.raises(ValueError, match=r"q has 5 value\(s\) and dq 5; the robot has nq = 6 and nv = 6"):
        compute_state(robot, data, np.zeros(5), np.zeros(5))


def test_a_urdf_path_that_is_a_folder_says_so(tmp_path):
    from safeqp_cli.robot import RobotModelError

    with pytest.raises(RobotModelError, match="a folder, not a URDF file"):
        load_robot(RobotConfig(urdf=str(tmp_path)))
