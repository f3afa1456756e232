# A two-obstacle scenario set for the ablation (make ablation): 50 scenarios drawn like the paper's,
# each with two obstacles on the free motion (other links, other times). Keys not given here keep
# the paper's values (configs/paper.yaml).
scenarios:
  count: 50                         # scenarios to find
  seed: 2                           # root seed
  obstacles: 2                      # obstacles per scenario
