# The constraint options chosen to hold the limits (docs/ablation.md, docs/heldout.md: no sample of the
# 1600 scenarios of ten sets is over a limit): the paper's setup, limits (E_safe, d_safe, kappa_E, F_safe),
# controller and dt = 2 ms, changing only the constraints. Without the force normal guard, which the
# combination had as it was chosen (configs/ablation/safest_normal_guard.yaml; docs/heldout.md, "Why safest
# has no normal guard").
# Keys not given here keep the paper's values (configs/paper.yaml).
constraints:
  correction_metric: inertia        # when rows bind, the torque nearest tau* in the M^-1 norm (docs/method.md)
  torque_limit: qp                  # |tau| <= tau_max inside the QP; rows softened only if they cannot hold
  prediction_passes: 3              # rows at the pose the applied torque leads to [-]
  safety:
    - type: impact_energy
      per_link: true                # a row at every link: the approaching point may jump between links
      predict: true                 # distance, direction, Jacobian and mass of the next sample
      margin: 0.02                  # E_imp <= 0.98 E_lim [-]
      axis_limit: true              # a point on a joint axis (J_ap = 0) gets its neighbours' row
    - type: contact_force
      activation_distance: 0.002    # rows 2 mm before contact: the first contact sample is limited [m]
      pose: both                    # contact points and Jacobians of now and of the next sample
      margin: 0.02                  # F <= 0.98 F_safe [-]
    - type: joint_velocity
      limit: 6.0                    # |dq_k+1| <= 6 rad/s: caps runaway joints (docs/ablation.md) [rad/s]
