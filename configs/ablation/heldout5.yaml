# A fifth held-out set, drawn after the velocity limit of 8 rad/s (configs/ablation/safest_cap8.yaml) was
# tried on the fourth: 200 scenarios drawn as the paper's, from seed 7 (docs/heldout.md).
scenarios:
  count: 200                        # scenarios to find
  seed: 7                           # root seed (paper 0, fresh 1, two obstacles 2, held out 3 to 6)
