# Section 4.2, case 3: S = [sgn(x'), x', |x'| x'], P = [fC, fv, fd]; k1 = 80, Gamma = diag(10).
controller:
  ros__parameters:
    regressor: case3
    k1: 80.0
    gamma: [10.0]
    # the axis's peak force (tracking the reference takes some 22 N); every config sets it
    u_max: 100.0
