# configs/safest.yaml without its joint-velocity limit, kept to show what the cap removes (docs/ablation.md:
# runaway joints in the torque norm; with the inertia metric, softened steps). Keys not given here keep the
# paper's values.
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
