# The study on the UR5 (ur5.yaml): each law and dynamics, per joint, in RMS e over the last
# second of 5.5 s, at nominal, with the fixed-model law's coefficients 30 % off, and with a 2 kg
# payload attached at 2.5 s (the last second then starts 2 s after it). `study --study arm.yaml
# --offline`; doc/robot.md has the table.
robot: ur5.yaml
duration: 5.5
coefficients_off: 0.3
payload: {mass: 2.0, start: 2.5}
cases:
  # no friction compensation: the URDF's arm, the PID-type law (u = M q''r + C q'r + g + k1 r)
  - {case: pid, controller: {dynamics: model, regressor: pid, gamma: [0.0]}}
  # the anchor: the URDF's arm and a fixed Coulomb plus viscous feedforward at xd', as UR's
  # friction model controller adds on top of the robot's gravity and inertia compensation
  - {case: anchor, model: plant,
     controller: {dynamics: model, law: static_feedforward, friction.model: stiction}}
  # the paper's case 3 at each joint, the coupling and gravity left to it
  - {case: case3, controller: {dynamics: none}}
  # case 3 with the URDF's arm, then with the payload learnt as well
  - {case: case3-model, controller: {dynamics: model}}
  - {case: case3-adaptive, controller: {dynamics: adaptive}}
