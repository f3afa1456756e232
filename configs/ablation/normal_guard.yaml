# Ablation variant: contacts within 2 mm of the obstacle's centre, where the contact normal is
# ill-defined, bound every component of the force (docs/method.md).
constraints:
  safety:
    - type: impact_energy
    - type: contact_force
      normal_guard: 0.002           # [m]
