# Identify and compensate, or adapt? The model-based laws with the identified axis against the
# paper's adaptive laws, on the plant they were identified on and on others. Run it with
#   study --study comparison.yaml [--offline]
# "identified: identify" identifies the nominal plant first (as the identify command does); a
# path to an identified.yaml uses that one instead. Every law runs with k1 = 80, the gain of the
# paper's cases 3 and 4 (the RBF network keeps its section-4 gains and 5 kHz rate).
duration: 5.0
# As in section 4 (study.yaml), the laws run as the paper's do: from the reference's position but on its velocity
# error (xd'(0) = pi, the axis at rest), with no limit on the command and no fault but the
# offline core's divergence at 10 m. The shipped configurations engage the velocity too, limit
# the command to what the axis can take and fault as a drive does; the study sets them back.
controller: {engage.velocity: false, u_max: 0.0, following_error_limit: 10.0}
identified: identify
plants:
  nominal: {}
  # the axis after identification: fC and fS 30 % up, the bristles half as stiff, 20 % more
  # mass, and fC drifting up by another 0.06 N/s over the run as the axis warms
  changed:
    scale: {friction.fc: 1.3, friction.fs: 1.3, friction.sigma0: 0.5, mass: 1.2}
    set: {drift.fc: 0.06}
  # an external force d(t) = 0.5 + 1.0 sin(2 pi 2 t) N
  disturbed:
    set: {disturbance.constant: 0.5, disturbance.amplitude: 1.0, disturbance.frequency: 2.0}
cases:
  - {case: pid, params: pid.yaml, k1: [80.0]}
  - {case: static_feedforward, params: static_feedforward.yaml, model: identified, k1: [80.0]}
  - {case: lugre_observer, params: lugre_observer.yaml, model: identified, k1: [80.0]}
  - {case: case3, params: case3.yaml}
  - {case: case4, params: case4.yaml}
  - {case: nn, params: nn.yaml}
