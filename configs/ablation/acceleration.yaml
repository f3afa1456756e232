# Ablation variant: the paper's constraints in the acceleration form (eq. 23, 26).
constraints:
  formulation: acceleration
