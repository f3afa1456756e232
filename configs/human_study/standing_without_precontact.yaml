# standing.yaml with the constraints of configs/safest.yaml but its early force rows: the candidate of
# docs/heldout.md ("Without the early force rows, every set") on the human of body parts (docs/human.md).
extends: [standing.yaml, ../ablation/safest_without/precontact.yaml]
