# A seventh held-out set, drawn after safest without the force normal guard (now configs/safest.yaml) was
# tried on the nine sets before it: 200 scenarios drawn as the paper's, from seed 9 (docs/heldout.md).
scenarios:
  count: 200                        # scenarios to find
  seed: 9                           # root seed (paper 0, fresh 1, two obstacles 2, held out 3 to 8)
