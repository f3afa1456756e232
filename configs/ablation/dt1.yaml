# Ablation variant: the paper's constraints with a 1 ms time step (paper Sec. VIII).
simulation:
  dt: 0.001                         # [s]
