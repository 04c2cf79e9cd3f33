# Section 4.2, case 4: S = [sgn(x'), x', |x'| x', |x'|^(1/2) sgn(x')], P = [fC, fv, fd, fr];
# k1 = 80, Gamma = diag(10).
controller:
  ros__parameters:
    regressor: case4
    k1: 80.0
    gamma: [10.0]
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
