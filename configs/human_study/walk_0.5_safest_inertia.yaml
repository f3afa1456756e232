# walk_0.5.yaml with the constraints of configs/ablation/safest_inertia.yaml: safest with the QP's torque nearest
# tau* in the M^-1 norm when rows bind (docs/human.md).
extends: [walk_0.5.yaml, ../ablation/safest_inertia.yaml]
