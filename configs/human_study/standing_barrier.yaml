# standing_safest.yaml with the speed barrier (docs/method.md) in place of the impact-energy rows: the
# rows keep h_k+1 >= (1 - alpha) h_k of the approach-speed margin, so the arm brakes before the limit (docs/human.md).
extends: standing_safest.yaml
constraints:
  safety:
    - type: speed_barrier
      decay: 0.2                    # alpha [-]
      margin: 0.02                  # [-]
    - type: contact_force
      activation_distance: 0.002    # [m]
      pose: both
      margin: 0.02                  # [-]
    - type: joint_velocity
      limit: 6.0                    # [rad/s]
