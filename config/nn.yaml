# Section 4.3: Gaussian RBF network; its 100 nodes (a 10 x 10 grid) and sigma^2 = 10 are the
# defaults of the nn.* parameters. k1 = 10, Gamma = diag(100).
# Runs at 5 kHz: at 1 kHz these gains start the adaptation loop at omega T = 1.6 and it
# diverges (see friction_servo_ros/core/controller.py); at 5 kHz omega T = 0.3.
/**:
  ros__parameters:
    rate: 5000.0
controller:
  ros__parameters:
    regressor: nn
    k1: 10.0
    gamma: [100.0]
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
