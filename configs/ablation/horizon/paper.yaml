# The paper's setup simulated for 8 s instead of 5 s, to see when the goals arrive that the 5-s success
# test misses (docs/horizon.md). The first 5 s are those of a 5-s run, bit for bit: `safeqp compare
# --until 5` judges these runs as the 5-s runs.
extends: ../../paper.yaml
simulation:
  duration: 8.0                     # [s]
