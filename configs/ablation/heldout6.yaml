# A sixth held-out set, drawn after the inertia metric (configs/safest.yaml, correction_metric) was tried on
# the eight sets before it: 200 scenarios drawn as the paper's, from seed 8 (docs/heldout.md).
scenarios:
  count: 200                        # scenarios to find
  seed: 8                           # root seed (paper 0, fresh 1, two obstacles 2, held out 3 to 7)
