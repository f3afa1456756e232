# The paper's dropped scenario 50 (Sec. VII-C), built by hand (make reproduction): the human on
# top of the second joint, so that links 1 and 2 touch it all the time at contact points on (or
# next to) the axes of joints 1 and 2, where the contact Jacobian vanishes. Start and goal are
# those of scenario 0 of the paper's set (configs/paper.yaml, seed 0). Joint 2 is at
# (0, 0, 0.6) m whatever q (joint 1 turns about the vertical through it).
scenarios:
  explicit:                         # stored as given, no success filter
    - q0: [-0.685721, -0.282673, -1.299952, 2.066140, 0.572760, -1.712995]   # [rad]
      goal: [-1.682435, -0.819156, 0.963787]                                  # [m]
      obstacles: [[0.0, 0.0, 0.6]]                                            # on joint 2 [m]
    - q0: [-0.685721, -0.282673, -1.299952, 2.066140, 0.572760, -1.712995]
      goal: [-1.682435, -0.819156, 0.963787]
      obstacles: [[0.0, 0.0, 0.605]]                                          # 5 mm above joint 2
    - q0: [-0.685721, -0.282673, -1.299952, 2.066140, 0.572760, -1.712995]
      goal: [-1.682435, -0.819156, 0.963787]
      obstacles: [[0.0, 0.0, 0.4]]                                            # on link 1, 0.2 m below joint 2
