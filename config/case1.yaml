# Section 4.2, case 1: S = [sgn(x')], P = fC; k1 = 10, Gamma = diag(0.1).
controller:
  ros__parameters:
    regressor: case1
    k1: 10.0
    gamma: [0.1]
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
