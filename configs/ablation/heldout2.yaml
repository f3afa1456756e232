# A second held-out set, drawn after every option of configs/safest.yaml but impact_energy.axis_limit was
# chosen (its scenario 80 showed the case that option handles): 200 scenarios
# drawn as the paper's, from seed 4 (docs/heldout.md).
scenarios:
  count: 200                        # scenarios to find
  seed: 4                           # root seed (paper 0, fresh 1, two obstacles 2, held out 3)
