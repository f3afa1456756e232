# The paper's study (Sec. V-VII; docs/method.md): 50 randomized scenarios, each simulated
# without and with the safety constraints. Every key is written out with its
# paper value; delete a key to fall back to the same default. SI units, angles in rad.

robot:
  urdf: ../urdf/myrobot.urdf        # relative to this file
  points: [link01, link02, link03, link04, link05, link06, endeffector]  # link end points p1..p7: link i is p_i -> p_i+1, both ends fixed in one body
  radii: 0.0                        # capsule radius of each link [m]: one value per link, or one for all; 0: the paper's wire
  torque_limit: null                # tau_max [N m]: one value, one per joint, or null: the URDF's effort limits (320 each)
  gravity: [0.0, 0.0, -9.81]        # [m/s^2]
  friction:
    viscous: [0.24150, 0.37328, 0.24150, 0.37328, 0.24150, 0.37328]   # D_v [N m s/rad]
    coulomb: [0.31909, 0.18130, 0.31909, 0.18130, 0.31909, 0.18130]   # D_s [N m]
  locked_joints: {}                 # joint: position [rad, or m] held fixed, out of the model (e.g. a Panda's fingers)

controller:
  stiffness: 175.0                  # K_t [N/m]
  damping: 7.5                      # joint damping B [N m s/rad]
  approach_time: 2.5                # T*: spring end reaches the goal [s]
  regularization: 0.01              # epsilon of the QP objective [-]
  spring_wrench: point              # point (J_v^T F) | paper_code (adds J_w^T (p x F), as the paper's MATLAB)
  tasks: []                         # tasks added to the end point's, each in its null space (docs/method.md); the paper has none
  # Available: {type: posture, stiffness: 20.0 [N m/rad], damping: 0.0 [N m s/rad], weight: 1.0 [-],
  #             nominal: null (the start q0) or one value per joint [rad]}
  #            {type: orientation, stiffness: 50.0 [N m/rad], damping: 0.0 [N m s/rad], weight: 1.0 [-],
  #             rpy: null (the start orientation) or [roll, pitch, yaw] in world [rad]}

human:
  stiffness: 30000.0                # k_h [N/m] (30 N/mm)
  radius: 0.01                      # contact radius r_phi [m]
  damping: 0.1                      # D_phi [N s/m]
  contact: clamped                  # clamped: cannot move away (quasi-static limits) | free: transient limits
  mass: null                        # m_H [kg] for limits.mass_model: reduced; null: none (a body region sets it)
  model: null                       # a human of body parts, e.g. ../configs/humans/standing.yaml (each part with
                                    # its region's limits); null: the paper's point human (docs/human.md)

limits:
  energy_safe: 3.0                  # E_safe [J]
  distance_safe: 0.1                # d_safe [m]
  energy_slope: 17.5                # kappa_E [J/m] = (10 - 3) / (0.5 - 0.1)
  force_safe: 150.0                 # F_safe [N]
  body_region: null                 # an ISO/TS 15066 region of configs/body_regions.yaml (chest, hands_fingers, ...):
                                    # sets force_safe, energy_safe = F^2/(2k), human.stiffness and human.mass unless
                                    # given beside it (design estimates, not a certification); null: the paper's
  mass_model: robot                 # robot: m_ap in E_imp (the paper) | reduced: 1 / (1/m_H + 1/m_ap)

constraints:
  safety:                           # the safety constraints of the QP, each chosen by its type
    - type: impact_energy           # impact-energy row (eq. 24), one per obstacle with an approaching point
      per_link: false               # true: one row per link with an approaching part
      predict: false                # true: rows at the pose predicted for the end of the step
      margin: 0.0                   # rows hold E_imp <= (1 - margin) E_lim [-]
      min_jacobian_norm: 0.0        # below this |J_ap| the point's kinetic-energy bound replaces the row [m/rad]
      axis_limit: false             # true: a point on a joint axis gets the row of its neighbours on the link
    - type: contact_force           # contact-force row (eq. 25), one per link in contact
      activation_distance: 0.0      # rows for links within r_phi + this distance, before contact [m]
      pose: current                 # current | predicted | both: where contact points and Jacobians are taken
      normal_guard: 0.0             # contacts this near the obstacle's centre bound the whole force [m]
      whole_force_gap: 0.0          # so do contacts whose surface gap is below this (spheres, capsules) [m]
      margin: 0.0                   # rows hold F <= (1 - margin) F_safe [-]
  # Also available: {type: speed_barrier, decay: 0.2, margin: 0.0, braking_deceleration: 0.0 [m/s^2]}
  # and {type: joint_velocity, limit: 6.0 [rad/s]} (docs/method.md); configs/safest.yaml is the
  # combination that holds the limits.
  formulation: torque               # torque (eq. 24, 25) | acceleration (eq. 23, 26)
  torque_limit: clip                # clip: QP solution clipped to +-tau_max (eq. 53) | qp: limits inside the QP
  correction_metric: torque         # torque: nearest |tau - tau*| (eq. 47) | inertia: nearest in the M^-1 norm [-]
  prediction_passes: 3              # most QP solves per step for rows at the predicted pose [-]
  slack_penalty: 100000.0           # cost per N m of slack of a softened safety row (torque_limit: qp) [N m]
  degenerate_jacobian_norm: 0.001   # contact Jacobians below this norm are flagged [m/rad]
  degenerate_singular_value: 0.0    # also flag those whose smallest inverted singular value is below this; 0: off [m/rad]

simulation:
  dt: 0.002                         # time step [s]
  duration: 5.0                     # simulated time [s]
  max_joint_velocity: 1000.0        # faster joints end a scenario as diverged [rad/s]

solver:
  name: clarabel                    # clarabel | daqp
  max_iter: 200                     # iteration cap [-]
  tolerance: 1.0e-8                 # feasibility and gap tolerance [-]

scenarios:
  count: 50                         # scenarios to find
  seed: 0                           # root seed of the per-try random streams
  max_tries: 1000000                # give up after this many tries
  goal_box_xy: 2.5                  # goal x, y uniform in [-2.5, 2.5] [m]
  goal_box_z: [0.0, 2.5]            # goal z uniform in [0, 2.5] [m]
  goal_min_xy: 1.0                  # keep goals with |goal_xy| > 1 [m]
  goal_radius: [1.5, 2.5]           # keep goals with 1.5 < |goal| < 2.5 [m]
  start_min_xy: 1.0                 # keep starts with end-effector |p_xy| > 1 [m]
  start_goal_distance: 2.0          # start end-effector at least 2 m from the goal [m]
  joint_range: 3.141592653589793    # q0 uniform in [-pi, pi], within the URDF's position limits [rad]
  success_tolerance: 0.01           # final distance to the goal [m]
  success_velocity: 0.01            # final velocity toward the goal at most [m/s]
  success_samples: 10               # the success test holds at the last 10 samples
  obstacle_links: [2, 6]            # obstacle on a link drawn from 2..6 (link 1 only spins)
  obstacles: 1                      # obstacles per scenario [-]: each at a sample of its own, on a link not yet used while any is left
  start_free: false                 # true: reject tries whose start pose touches an obstacle (within r_phi at t = 0); a human.model always does
  human_speed: 0.0                  # a walking human [m/s] (ISO 13855: 1.6), at its point when the free motion passes; 0: at rest
  human_direction: toward_base      # toward_base | away_from_base
  human_walk: stop                  # stop: stands at its point from then on | through: walks on to the end
