# configs/safest.yaml with its joint-velocity limit at 8 rad/s instead of 6: tried after the fourth
# held-out set, whose one breaching scenario (196) it kept within the limits in the torque norm; as safest
# is now (the inertia metric, no normal guard) both values hold the eight sets it runs on
# (docs/heldout.md). Keys not given here keep the paper's values.
constraints:
  correction_metric: inertia        # as configs/safest.yaml [-]
  torque_limit: qp
  prediction_passes: 3
  safety:
    - type: impact_energy
      per_link: true
      predict: true
      margin: 0.02                  # [-]
      axis_limit: true
    - type: contact_force
      activation_distance: 0.002    # [m]
      pose: both
      margin: 0.02                  # [-]
    - type: joint_velocity
      limit: 8.0                    # [rad/s]
