# The UR5 preset with the constraint options that hold the limits (docs/robots.md).
extends: [../ur5.yaml, ../safest.yaml]
