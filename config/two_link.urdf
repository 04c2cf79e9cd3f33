<?xml version="1.0"?>
<!-- A planar two-link arm in a vertical plane, for friction_servo_ros's tests and examples: two
     uniform bars turning about y (the axis -y, so that a positive angle lifts the bar from the
     horizontal +x towards +z against gravity). Its dynamics have a closed form (test/arm_oracle.py):
     l1 = 0.5 m, l2 = 0.4 m, m1 = 2.0 kg, m2 = 1.2 kg, centres of mass at mid-length, and
     I = m l^2 / 12 about each bar's centre in the plane of motion. -->
<robot name="two_link">
  <link name="base_link">
    <visual><geometry><box size="0.08 0.08 0.08"/></geometry></visual>
  </link>
  <link name="upper_link">
    <inertial><origin xyz="0.25 0 0"/><mass value="2.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0416667" iyz="0" izz="0.0416667"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.03" length="0.5"/></geometry></visual>
  </link>
  <link name="lower_link">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.2"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.025" length="0.4"/></geometry></visual>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/><child link="upper_link"/><axis xyz="0 -1 0"/>
    <limit effort="40" velocity="6.0" lower="-3.1416" upper="3.1416"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_link"/><child link="lower_link"/><origin xyz="0.5 0 0"/><axis xyz="0 -1 0"/>
    <limit effort="20" velocity="6.0" lower="-3.1416" upper="3.1416"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="lower_link"/><child link="tip"/><origin xyz="0.4 0 0"/>
  </joint>
</robot>
