# The simulation study of section 4: every case runs the same reference and plant (the
# parameter defaults: xd = 0.5 sin(2 pi t), LuGre, lambda = 50, ki = 0, k2 = 0, theta^(0) = 0)
# for 5 s. Each case names its --params-file; "k1" lists gains run one after another.
duration: 5.0
# Section 4 runs the paper's law as it stands: from the reference's position but on its velocity
# error (xd'(0) = pi, the axis at rest), with no limit on the command and no fault but the
# offline core's divergence at 10 m. The shipped configurations engage the velocity too, limit
# the command to what the axis can take and fault as a drive does; the study sets them back.
controller: {engage.velocity: false, u_max: 0.0, following_error_limit: 10.0}
cases:
  - {case: pid, params: pid.yaml, k1: [10.0, 30.0, 50.0, 100.0, 200.0, 500.0]}
  - {case: case1, params: case1.yaml}
  - {case: case2, params: case2.yaml}
  - {case: case3, params: case3.yaml}
  - {case: case4, params: case4.yaml}
  - {case: nn, params: nn.yaml}
  # not the paper's: its RBF case at 1 kHz with the normalised step (see nn_normalized.yaml)
  - {case: nn_normalized, params: nn_normalized.yaml}
