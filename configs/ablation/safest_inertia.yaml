# configs/safest.yaml with the QP's torque nearest tau* in the M^-1 norm when rows bind (Gauss's least
# constraint, docs/method.md): tried after the fifth held-out set, whose one breaching scenario (185) a
# binding row's correction on the light wrist joints led into (docs/heldout.md). Keys not given here keep
# safest's values.
extends: ../safest.yaml
constraints:
  correction_metric: inertia        # torque | inertia [-]
