# Section 4.1 of Ge, Lee & Ren (2001): the PID-type law u = k1 r + ki int(r), adaptation off.
# The paper runs k1 in {10, 30, 50, 100, 200, 500} (see study.yaml); set one with -p k1:=200.0.
controller:
  ros__parameters:
    regressor: pid
    gamma: [0.0]
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
    # at k1 = 10 this law follows up to 6 cm behind: its fault sits above that
    following_error_limit: 0.1
