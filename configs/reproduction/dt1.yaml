# The paper's 50 scenarios (seed 0) rerun with a 1 ms step (make reproduction): the paper's
# 2 ms explicit step is unstable for the joint damping in folded configurations (docs/method.md).
simulation:
  dt: 0.001                         # [s]
