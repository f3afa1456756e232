# Ablation variant: one impact-energy row per link with an approaching part (paper Sec. VIII),
# instead of one at the nearest approaching point. Everything else is the paper's.
constraints:
  safety:
    - type: impact_energy
      per_link: true
    - type: contact_force
