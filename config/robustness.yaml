# Robustness over plant uncertainty: every law on the same sampled plants. Run it with
#   robustness [this file] [--samples N] [--workers N] [--scheduler ADDRESS] [--output DIR]
# The plant is the parameter defaults (the LuGre benchmark axis) with "plant" over them, and each
# uncertain parameter drawn from its distribution (uniform and log-uniform on [low, high];
# normal with mean and std, truncated to [low, high]) by a seeded design (sobol or lhs).
# Every law's --params-file is read as the nodes read it; "set" changes its controller values,
# "model: nominal" gives a model-based law the nominal axis (what a perfect identification of
# the nominal plant would give it), "model: PATH" an identify's identified.yaml.
samples: 1024
design: sobol
seed: 0
duration: 5.0
# As in section 4 (study.yaml), the laws run as the paper's do: from the reference's position but on its velocity
# error (xd'(0) = pi, the axis at rest), with no limit on the command and no fault but the
# offline core's divergence at 10 m. The shipped configurations engage the velocity too, limit
# the command to what the axis can take and fault as a drive does; the study sets them back.
controller: {engage.velocity: false, u_max: 0.0, following_error_limit: 10.0}
# rate: 1000.0        # one control rate for every law; by default each law's own (nn: 5 kHz)
plant: {}
uncertain:
  mass: {distribution: uniform, low: 0.7, high: 1.5}
  friction.fc: {distribution: uniform, low: 0.7, high: 1.5}
  friction.fs: {distribution: uniform, low: 1.0, high: 2.2}
  friction.fv: {distribution: uniform, low: 0.2, high: 0.8}
  friction.vs: {distribution: log-uniform, low: 5.0e-4, high: 2.0e-3}
  friction.sigma0: {distribution: log-uniform, low: 3.0e+4, high: 3.0e+5}
  friction.sigma1: {distribution: log-uniform, low: 100.0, high: 1000.0}
  disturbance.amplitude: {distribution: normal, mean: 0.0, std: 0.3, low: -1.0, high: 1.0}
  noise.velocity_std: {distribution: uniform, low: 0.0, high: 2.0e-3}
laws:
  - {law: pid, params: pid.yaml, set: {k1: 80.0}}
  - {law: case1, params: case1.yaml}
  - {law: case2, params: case2.yaml}
  - {law: case3, params: case3.yaml}
  - {law: case4, params: case4.yaml}
  - {law: nn, params: nn.yaml}
  - {law: static_feedforward, params: static_feedforward.yaml, model: nominal, set: {k1: 80.0}}
  - {law: lugre_observer, params: lugre_observer.yaml, model: nominal, set: {k1: 80.0}}
