# Ablation variant: the impact-energy row at the pose predicted for the end of the step (its
# distance, direction, Jacobian and effective mass), with a 1 % margin on E_lim.
constraints:
  safety:
    - type: impact_energy
      predict: true
      margin: 0.01                  # [-]
    - type: contact_force
