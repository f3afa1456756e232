# standing_safest.yaml with contact_force.whole_force_gap: every contact within 2 mm of a sphere's surface
# bounds every component of the force, not only the one along its normal (docs/human.md).
extends: standing_safest.yaml
constraints:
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
      whole_force_gap: 0.002        # rows on every component of the force within 2 mm of the surface [m]
    - type: joint_velocity
      limit: 6.0                    # [rad/s]
