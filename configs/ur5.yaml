# The paper's study on a Universal Robots UR5 (docs/robots.md). Its URDF comes from the
# example-robot-data package (pip install 'safeqp[robots]'); keys not given here keep the
# paper's values (configs/paper.yaml).

robot:
  urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
  # wire points: the joint origins (each fixed in the body before it) and the flange (ee_link)
  points: [shoulder_link, upper_arm_link, forearm_link, wrist_1_link, wrist_2_link, wrist_3_link, ee_link]
  # capsule radii [m] covering the URDF's collision meshes (safeqp_cli.collision.covering_radii: each mesh
  # vertex goes to the nearest link fixed in its body), rounded up to the mm; the upper arm's 0.183 m holds
  # its tube, 0.12 m off the wire that joins the joint origins
  radii: [0.088, 0.183, 0.081, 0.064, 0.064, 0.044]
  torque_limit: null                # the URDF's effort limits: 150 N m (joints 1-3), 28 N m (joints 4-6)
  friction:                         # no published joint friction: none [N m s/rad], [N m]
    viscous: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    coulomb: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

# The paper's scenario boxes scaled by 0.334, the ratio of the largest end-effector distance from
# the world origin over 20000 random starts: 1.03 m for the UR5, 3.09 m for the paper's arm.
scenarios:
  goal_box_xy: 0.84                 # [m]
  goal_box_z: [0.0, 0.84]           # [m]
  goal_min_xy: 0.33                 # [m]
  goal_radius: [0.5, 0.84]          # [m]
  start_min_xy: 0.33                # [m]
  start_goal_distance: 0.67         # [m]
  obstacle_links: [1, 6]            # every UR5 wire link moves (the shoulder offset turns with joint 1)
  start_free: true                  # no start touching the human: the links near the base pass the obstacle's point at t = 0 too
constraints:
  degenerate_singular_value: 0.001   # also flag a contact Jacobian whose smallest inverted singular value is below the norm test's 1e-3 m/rad: its force map amplifies by over 1e3 [m/rad]
