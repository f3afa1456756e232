# Ablation variant: force rows from the current pose and from the pose predicted for the end of
# the step, where the force of this step's torque is checked.
constraints:
  safety:
    - type: impact_energy
    - type: contact_force
      pose: both
