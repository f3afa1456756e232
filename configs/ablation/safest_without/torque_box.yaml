# configs/safest.yaml without the torque limits inside the QP, everything else as there: what that
# option adds to the combination (docs/heldout.md, "Each option taken back, second held-out set");
# keys not given are safest.yaml's.
extends: ../../safest.yaml
constraints:
  torque_limit: clip                # the QP's torque clipped to +-tau_max after it, as the paper
