# A six-joint arm's axis set under one controller, one plant and one trajectory node: heavy
# base joints with high friction, light wrist joints with little. Each joint is its own LuGre
# axis (no coupling between them) on the case 3 regressor, k1 scaled with the joint's mass, and
# follows its own sinusoid,
# the wrist joints' from rest (a phase of pi/2, joined by the law's engagement). Every parameter not given per joint is the plain one's (the
# parameter defaults; Gamma = diag(10) as case 3).
/**:
  ros__parameters:
    joints: [base, shoulder, elbow, wrist1, wrist2, wrist3]
plant:
  ros__parameters:
    base: {mass: 8.0, friction: {fc: 4.0, fs: 6.0, fv: 1.5}}
    shoulder: {mass: 6.0, friction: {fc: 3.0, fs: 4.5, fv: 1.2}}
    elbow: {mass: 3.0, friction: {fc: 2.0, fs: 3.0, fv: 0.8}}
    wrist1: {mass: 0.8, friction: {fc: 0.6, fs: 0.9, fv: 0.2}}
    wrist2: {mass: 0.5, friction: {fc: 0.4, fs: 0.6, fv: 0.15}}
    wrist3: {mass: 0.3, friction: {fc: 0.3, fs: 0.45, fv: 0.1}}
trajectory:
  ros__parameters:
    base: {sinusoid: {amplitude: 0.4, frequency: 0.5}}
    shoulder: {sinusoid: {amplitude: 0.3, frequency: 0.5, phase: 1.5708}}
    elbow: {sinusoid: {amplitude: 0.5, frequency: 0.8, phase: 3.1416}}
    wrist1: {sinusoid: {amplitude: 0.5}}
    wrist2: {sinusoid: {amplitude: 0.5, frequency: 1.2, phase: 1.5708}}
    wrist3: {sinusoid: {amplitude: 0.4, frequency: 1.5, phase: 1.5708}}
controller:
  ros__parameters:
    regressor: case3
    gamma: [10.0]
    base: {k1: 400.0}
    shoulder: {k1: 300.0}
    elbow: {k1: 150.0}
    wrist1: {k1: 80.0}
    wrist2: {k1: 60.0}
    wrist3: {k1: 40.0}
