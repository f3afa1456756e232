# A fourth held-out set, drawn after every option of configs/safest.yaml was chosen and checked on the third:
# 200 scenarios drawn as the paper's, from seed 6 (docs/heldout.md).
scenarios:
  count: 200                        # scenarios to find
  seed: 6                           # root seed (paper 0, fresh 1, two obstacles 2, held out 3, 4 and 5)
