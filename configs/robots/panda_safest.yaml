# The Panda preset with the constraint options that hold the limits (docs/robots.md).
extends: [../panda.yaml, ../safest.yaml]
