# configs/safest.yaml without the force rows at the current pose, everything else as there: what
# that option adds to the combination (docs/heldout.md, "Each option taken back, second held-out
# set"); keys not given are safest.yaml's.
extends: ../../safest.yaml
constraints:
  safety:                          # a list is replaced whole, not merged: all of safest.yaml's rows
    - type: impact_energy
      per_link: true                # a row at every link: the approaching point may jump between links
      predict: true                 # distance, direction, Jacobian and mass of the next sample
      margin: 0.02                  # E_imp <= 0.98 E_lim [-]
      axis_limit: true              # a point on a joint axis (J_ap = 0) gets its neighbours' row
    - type: contact_force
      activation_distance: 0.002    # rows 2 mm before contact: the first contact sample is limited [m]
      pose: predicted               # contact points and Jacobians of the next sample only
      margin: 0.02                  # F <= 0.98 F_safe [-]
    - type: joint_velocity
      limit: 6.0                    # |dq_k+1| <= 6 rad/s: caps runaway joints (docs/ablation.md) [rad/s]
