# An eighth held-out set, drawn after safest without its early force rows
# (configs/ablation/safest_without/precontact.yaml) was tried on the ten sets before it: 200 scenarios drawn
# as the paper's, from seed 10 (docs/heldout.md, "Without the early force rows, every set").
scenarios:
  count: 200                        # scenarios to find
  seed: 10                          # root seed (paper 0, fresh 1, two obstacles 2, held out 3 to 9)
