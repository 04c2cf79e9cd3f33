# The planar two-link arm of two_link.urdf (a vertical plane, gravity on), LuGre at both joints:
# the arm the tests check against its closed form (test/arm_oracle.py). Friction of a small
# geared joint, the elbow's half the shoulder's; sigma1 gives the pre-sliding ring a damping
# ratio near 0.3 (shoulder 51 rad/s at M11 = 0.77 kg m^2, elbow 125 rad/s at 0.064 kg m^2).
/**:
  ros__parameters:
    robot_description_file: package://friction_servo_ros/config/two_link.urdf
plant:
  ros__parameters:
    gravity: 9.80665
    shoulder: {friction: {fc: 1.0, fs: 1.5, fv: 0.3, vs: 0.01, sigma0: 2000.0, sigma1: 20.0}}
    elbow: {friction: {fc: 0.5, fs: 0.75, fv: 0.15, vs: 0.01, sigma0: 1000.0, sigma1: 5.0}}
