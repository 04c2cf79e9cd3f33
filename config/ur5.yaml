# A UR5 from its URDF (ur5.urdf: UR's published kinematics and masses), LuGre at every joint,
# under the paper's law lifted to the arm. The run of `study --study arm.yaml`; see doc/robot.md.
#
# Friction of a harmonic-drive joint's size, not identified on a UR5: Coulomb near 5 % of the
# joint's rated torque (8 N m of 150, 2 N m of 28), breakaway 1.4x to 1.5x that, viscous 6 and
# 1.5 N m s/rad, Stribeck 0.02 rad/s, bristles stiff enough for about 1 mrad of pre-sliding.
# Published identifications of the UR5 (Kovincic et al. 2019, Raviola et al. 2021) report
# Coulomb and viscous terms per joint; their figures were not at hand here, and these are
# of the size such joints have, not theirs.
# Armature: each joint's reflected rotor inertia, 0.4 kg m^2 (base to elbow) and 0.1 (wrists),
# the order of a small rotor through a 101:1 harmonic drive; UR publishes none.
/**:
  ros__parameters:
    robot_description_file: package://friction_servo_ros/config/ur5.urdf
    shoulder_pan_joint: {armature: 0.4}
    shoulder_lift_joint: {armature: 0.4}
    elbow_joint: {armature: 0.4}
    wrist_1_joint: {armature: 0.1}
    wrist_2_joint: {armature: 0.1}
    wrist_3_joint: {armature: 0.1}
plant:
  ros__parameters:
    # one TR-BDF2 step per period: the stiffest pre-sliding ring (141 rad/s) is 0.14 / step
    max_substep: 0.001
    # start at rest at the references' centre (the arm up, the forearm forward)
    shoulder_pan_joint: {initial_position: 0.0,
                         friction: {fc: 8.0, fs: 11.0, fv: 6.0, vs: 0.02, sigma0: 8000.0, sigma1: 150.0}}
    shoulder_lift_joint: {initial_position: -1.0,
                          friction: {fc: 8.0, fs: 11.0, fv: 6.0, vs: 0.02, sigma0: 8000.0, sigma1: 150.0}}
    elbow_joint: {initial_position: 1.2,
                  friction: {fc: 8.0, fs: 11.0, fv: 6.0, vs: 0.02, sigma0: 8000.0, sigma1: 150.0}}
    wrist_1_joint: {initial_position: -1.0,
                    friction: {fc: 2.0, fs: 3.0, fv: 1.5, vs: 0.02, sigma0: 2000.0, sigma1: 30.0}}
    wrist_2_joint: {initial_position: 0.0,
                    friction: {fc: 2.0, fs: 3.0, fv: 1.5, vs: 0.02, sigma0: 2000.0, sigma1: 30.0}}
    wrist_3_joint: {initial_position: 0.0,
                    friction: {fc: 2.0, fs: 3.0, fv: 1.5, vs: 0.02, sigma0: 2000.0, sigma1: 30.0}}
trajectory:
  ros__parameters:
    # each joint its own sinusoid about that pose, slower at the base
    shoulder_pan_joint: {sinusoid: {offset: 0.0, amplitude: 0.5, frequency: 0.4}}
    shoulder_lift_joint: {sinusoid: {offset: -1.0, amplitude: 0.4, frequency: 0.5}}
    elbow_joint: {sinusoid: {offset: 1.2, amplitude: 0.5, frequency: 0.6}}
    wrist_1_joint: {sinusoid: {offset: -1.0, amplitude: 0.6, frequency: 0.7}}
    wrist_2_joint: {sinusoid: {offset: 0.0, amplitude: 0.6, frequency: 0.8}}
    wrist_3_joint: {sinusoid: {offset: 0.0, amplitude: 0.8, frequency: 0.9}}
controller:
  ros__parameters:
    # the lifted law: the URDF's arm with a payload learnt, case 3 friction at each joint
    dynamics: adaptive
    dynamics.adapt: payload
    # over m, m c (3) and the inertia (6) of the payload
    dynamics.gamma: [100.0, 10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    regressor: case3
    lambda: 20.0
    # over [m^ (dynamics: none only), fC, fv, fd]: friction of N m learns at N m rates
    shoulder_pan_joint: {k1: 300.0, gamma: [10.0, 1000.0, 1000.0, 1000.0]}
    shoulder_lift_joint: {k1: 300.0, gamma: [10.0, 1000.0, 1000.0, 1000.0]}
    elbow_joint: {k1: 150.0, gamma: [10.0, 1000.0, 1000.0, 1000.0]}
    wrist_1_joint: {k1: 100.0, gamma: [10.0, 500.0, 500.0, 500.0]}
    wrist_2_joint: {k1: 100.0, gamma: [10.0, 500.0, 500.0, 500.0]}
    wrist_3_joint: {k1: 100.0, gamma: [10.0, 500.0, 500.0, 500.0]}
