# The combination as it was chosen (docs/ablation.md) and checked on five held-out sets: configs/safest.yaml
# with the force normal guard and the QP's torque nearest tau* in the plain torque norm, as the paper's QP.
# Kept for the pages' history: a binding row's correction on the light wrist joints breaks the limit in
# scenario 185 of the fifth held-out set (docs/heldout.md). Keys not given here keep safest's values.
extends: safest_normal_guard.yaml
constraints:
  correction_metric: torque         # torque | inertia [-]
