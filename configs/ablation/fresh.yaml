# A fresh scenario set for the ablation (make ablation): 200 scenarios drawn like the paper's
# (configs/paper.yaml) from another seed. Keys not given here keep the paper's values.
scenarios:
  count: 200                        # scenarios to find
  seed: 1                           # root seed (the paper's set is seed 0)
