# The Panda preset with the constraint options of configs/ablation/safest_inertia.yaml: safest with the QP's
# torque nearest tau* in the M^-1 norm when rows bind (docs/robots.md).
extends: [../panda.yaml, ../ablation/safest_inertia.yaml]
