# The paper's study with the spring torque of the paper's MATLAB code (make reproduction):
# tau_S = J_v^T F + J_w^T (p_x x F), the wrench about the world origin paired with the point
# Jacobian (docs/method.md, Controller). Its own scenario search: the free motion, and so the scenarios, differ.
# Keys not given here keep the paper's values (configs/paper.yaml).
controller:
  spring_wrench: paper_code
