# Ablation variant: |tau| <= tau_max inside the QP instead of clipping its solution (eq. 53); the
# safety rows are softened by slack variables when they cannot all hold.
constraints:
  torque_limit: qp
