# configs/safest.yaml simulated for 8 s instead of 5 s (configs/ablation/horizon/paper.yaml says why).
extends: ../../safest.yaml
simulation:
  duration: 8.0                     # [s]
