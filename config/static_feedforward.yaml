# Fixed static-map feedforward: u = m x''r + F(xd') + k1 r, with F the steady-state map of
# friction.model (LuGre's g(x') sgn(x') + sigma2 x' by default). Put the identified axis in with
# a second --params-file: identify's identified.yaml (mass, friction.*). k1 as the paper's PID.
controller:
  ros__parameters:
    law: static_feedforward
    feedforward_velocity: desired
    k1: 10.0
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
