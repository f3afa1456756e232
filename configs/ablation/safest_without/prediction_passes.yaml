# configs/safest.yaml without the second and third prediction passes, everything else as there: what
# that option adds to the combination (docs/heldout.md, "Each option taken back, second held-out
# set"); keys not given are safest.yaml's.
extends: ../../safest.yaml
constraints:
  prediction_passes: 1              # one prediction, under the torque without rows [-]
