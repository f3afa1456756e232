# Ablation variant: below |J_ap| = 0.03 m/rad (the paper's Fig. 9 guide line) the impact row is
# replaced by the bound on the point's whole kinetic energy (docs/method.md).
constraints:
  safety:
    - type: impact_energy
      min_jacobian_norm: 0.03       # [m/rad]
    - type: contact_force
