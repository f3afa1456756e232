# configs/safest.yaml with the force normal guard, everything else as there: the combination as it was
# chosen and checked on nine scenario sets, where the guard's rows at a link passing within 2 mm of the
# obstacle's centre leave scenario 196 of the fourth held-out set over the energy limit (docs/heldout.md).
# Keys not given here are safest.yaml's.
extends: ../safest.yaml
constraints:
  safety:                           # a list is replaced whole, not merged: all of safest.yaml's rows
    - type: impact_energy
      per_link: true                # a row at every link: the approaching point may jump between links
      predict: true                 # distance, direction, Jacobian and mass of the next sample
      margin: 0.02                  # E_imp <= 0.98 E_lim [-]
      axis_limit: true              # a point on a joint axis (J_ap = 0) gets its neighbours' row
    - type: contact_force
      activation_distance: 0.002    # rows 2 mm before contact: the first contact sample is limited [m]
      pose: both                    # contact points and Jacobians of now and of the next sample
      margin: 0.02                  # F <= 0.98 F_safe [-]
      normal_guard: 0.002           # within 2 mm of the obstacle's centre bound the whole force [m]
    - type: joint_velocity
      limit: 6.0                    # |dq_k+1| <= 6 rad/s: caps runaway joints (docs/ablation.md) [rad/s]
