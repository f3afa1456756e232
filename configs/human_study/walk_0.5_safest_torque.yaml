# walk_0.5.yaml with the constraints of configs/ablation/safest_torque.yaml: safest with the QP's torque
# nearest tau* in the plain torque norm, as it was chosen (docs/human.md).
extends: [walk_0.5.yaml, ../ablation/safest_torque.yaml]
