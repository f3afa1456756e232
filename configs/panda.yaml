# The paper's study on a Franka Emika Panda (docs/robots.md). Its URDF comes from the
# example-robot-data package (pip install 'safeqp[robots]'); keys not given here keep the
# paper's values (configs/paper.yaml).

robot:
  urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
  # wire points: shoulder (joints 1-2), elbow (joints 3, 4), forearm end (joints 5-6, as panda_link6: the
  # wrist offset to joint 7 is fixed in its body, not in panda_link5's), wrist (joint 7),
  # the hand's tool centre point; each segment is fixed in one body
  points: [panda_link1, panda_link3, panda_link4, panda_link6, panda_link7, panda_hand_tcp]
  # capsule radii [m] covering the URDF's collision meshes (safeqp_cli.collision.covering_radii: each mesh
  # vertex goes to the nearest link fixed in its body), rounded up to the mm
  radii: [0.130, 0.112, 0.117, 0.084, 0.104]
  torque_limit: null                # the URDF's effort limits: 87 N m (joints 1-4), 12 N m (joints 5-7)
  locked_joints:                    # the fingers, closed [m]: out of the model, their mass on the hand
    panda_finger_joint1: 0.0
    panda_finger_joint2: 0.0
  friction:                         # no published joint friction: none [N m s/rad], [N m]
    viscous: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    coulomb: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

controller:
  # The explicit step is stable while dt B lambda_max(M^-1) < 2 (docs/method.md). The Panda's light
  # wrist gives lambda_max(M^-1) up to 223 kg^-1 m^-2 over 500 random starts, so the paper's B = 7.5
  # would be unstable at dt = 2 ms; B = 2 keeps dt B lambda_max below 0.9.
  damping: 2.0                      # joint damping B [N m s/rad]
  # The point task leaves the 7-joint arm a 4-D null space, in which it drifts up to 1-4 rad over a
  # reach without a posture task (tests/test_tasks.py); this spring toward the start holds it.
  tasks:
    - type: posture
      stiffness: 20.0                 # K_p toward the start configuration [N m/rad]
      damping: 0.0                    # D_p: the joint damping B already damps every joint [N m s/rad]
      weight: 1.0                     # [-]
      nominal: null                   # null: the start configuration q0

# The paper's scenario boxes scaled by 0.413, the ratio of the largest end-effector distance from
# the world origin over 20000 random starts: 1.28 m for the Panda, 3.09 m for the paper's arm.
scenarios:
  goal_box_xy: 1.03                 # [m]
  goal_box_z: [0.0, 1.03]           # [m]
  goal_min_xy: 0.41                 # [m]
  goal_radius: [0.62, 1.03]         # [m]
  start_min_xy: 0.41                # [m]
  start_goal_distance: 0.83         # [m]
  obstacle_links: [1, 5]            # every Panda wire link moves
  start_free: true                  # no start touching the human: the links near the base pass the obstacle's point at t = 0 too
constraints:
  degenerate_singular_value: 0.001   # also flag a contact Jacobian whose smallest inverted singular value is below the norm test's 1e-3 m/rad: its force map amplifies by over 1e3 [m/rad]
