# Ablation variant: the speed barrier (docs/method.md) in place of the impact-energy rows, with
# the force rows and torque limits of configs/safest.yaml.
constraints:
  torque_limit: qp
  safety:
    - type: speed_barrier
      decay: 0.2                    # alpha of h_k+1 >= (1 - alpha) h_k [-]
      margin: 0.01                  # [-]
    - type: contact_force
      activation_distance: 0.002    # [m]
      pose: both
      margin: 0.01                  # [-]
      normal_guard: 0.002           # [m]
