# A third held-out set, drawn after every option of configs/safest.yaml was chosen (impact_energy.axis_limit
# included): 200 scenarios drawn as the paper's, from seed 5 (docs/heldout.md).
scenarios:
  count: 200                        # scenarios to find
  seed: 5                           # root seed (paper 0, fresh 1, two obstacles 2, held out 3 and 4)
