# A set held out from every choice of the constraint options: 100 scenarios drawn as the paper's,
# from seed 3 (docs/heldout.md).
scenarios:
  count: 100                        # scenarios to find
  seed: 3                           # root seed (the paper's set is seed 0, the fresh set 1, two obstacles 2)
