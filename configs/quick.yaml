# A tiny study for trying safeqp in seconds: three hand-placed scenarios, 1.5 s each.
# Keys not given here keep the paper's values (configs/paper.yaml). 1.5 s is shorter than the
# controller's 2.5 s approach (controller.approach_time), so no scenario reaches its goal here:
# analyze reports 0 goals in both arms; the contacts and the limits are what these scenarios show.

simulation:
  duration: 1.5                     # [s]

scenarios:
  explicit:                         # stored as given, no success filter
    - q0: [1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516]   # [rad]
      goal: [-1.667532, -0.327314, 0.220748]                              # [m]
      obstacles: [[0.8795, 0.0978, 0.6373]]                               # on link 6 at t = 0.6 s [m]
    - q0: [1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516]
      goal: [-1.667532, -0.327314, 0.220748]
      obstacles: [[0.6099, 0.1748, 0.155]]                                # on link 4 at t = 1.0 s
    - q0: [1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516]
      goal: [-1.667532, -0.327314, 0.220748]
      obstacles: [[0.3656, 0.2179, 0.1088]]                               # on link 3 at t = 1.3 s
