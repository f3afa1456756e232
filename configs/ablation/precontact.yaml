# Ablation variant: force rows for links within r_phi + 2 mm, before they touch (paper Sec. VIII);
# 2 mm is what a point at 1 m/s covers in one 2 ms step.
constraints:
  safety:
    - type: impact_energy
    - type: contact_force
      activation_distance: 0.002    # [m]
