# The UR5 preset with the constraint options of configs/ablation/safest_torque.yaml: safest with the QP's
# torque nearest tau* in the plain torque norm, as it was chosen (docs/robots.md).
extends: [../ur5.yaml, ../ablation/safest_torque.yaml]
