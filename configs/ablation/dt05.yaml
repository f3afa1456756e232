# Ablation variant: the paper's constraints with a 0.5 ms time step.
simulation:
  dt: 0.0005                        # [s]
