# Ablation variant: the paper's constraints, the QP's torque nearest tau* in the M^-1 norm instead of
# |tau - tau*| when rows bind (Gauss's least constraint, docs/method.md); without binding rows the
# torque is the paper's, tau*/(1 + eps).
constraints:
  correction_metric: inertia
