# Ablation variant: the paper's two rows and |dq_k+1| <= 6 rad/s on every joint (docs/method.md).
constraints:
  safety:
    - type: impact_energy
    - type: contact_force
    - type: joint_velocity
      limit: 6.0                    # dq_max [rad/s]
