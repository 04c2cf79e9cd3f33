# Section 4.3's RBF network and gains (k1 = 10, Gamma = diag(100)) at 1 kHz, the rate ros2_control
# runs at, with the normalised gradient step theta^ += T Gamma phi r / (1 + T phi^T Gamma phi)
# and m^ kept at 0.1 kg or more, which that step needs (see friction_servo_ros/core/controller.py).
# Not the paper's law: a different discretisation of (33), which bounds the step where the
# paper's diverges (at 1 kHz these gains start its adaptation loop at omega T = 1.6).
/**:
  ros__parameters:
    rate: 1000.0
controller:
  ros__parameters:
    regressor: nn
    k1: 10.0
    gamma: [100.0]
    adaptation: normalized
    mass_min: 0.1
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
