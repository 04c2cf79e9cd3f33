<?xml version="1.0"?>
<!-- A UR5 (CB3) for friction_servo_ros: UR's published kinematics (standard DH a, d, alpha)
     and dynamics (link masses, centres of mass), from "DH parameters for calculations of
     kinematics and dynamics", universal-robots.com. UR publishes no inertia tensors: each
     link's is a solid cylinder of its mass (axis, length, radius in the comments). Joint
     names and effort limits are ur_description's (150 N m base to elbow, 28 N m wrists);
     velocity limits pi rad/s. Link frames: joint i turns link i about its z axis; the
     inertial frames are the DH frames the centres of mass are given in. -->
<robot name="ur5">
  <link name="world"/>
  <link name="base_link">
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.075" length="0.08"/></geometry></visual>
  </link>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="base_link"/></joint>
  <link name="shoulder_link">
    <!-- cylinder along the DH z axis, 0.15 m long, radius 0.06 m -->
    <inertial><origin xyz="0 -0.00193 0.063549" rpy="1.5708 0 0"/><mass value="3.7"/>
      <inertia ixx="0.0102675" ixy="0" ixz="0" iyy="0.0102675" iyz="0" izz="0.00666"/></inertial>
    <visual><origin xyz="0 -0.00193 0.063549" rpy="1.5708 0 0"/><geometry><cylinder radius="0.06" length="0.15"/></geometry></visual>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="150" velocity="3.14159" lower="-6.28319" upper="6.28319"/>
  </joint>
  <link name="upper_arm_link">
    <!-- cylinder along the DH x axis, 0.425 m long, radius 0.054 m -->
    <inertial><origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/><mass value="8.393"/>
      <inertia ixx="0.012237" ixy="0" ixz="0" iyy="0.132451" iyz="0" izz="0.132451"/></inertial>
    <visual><origin xyz="-0.2125 0 0.11336" rpy="0 1.5708 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry></visual>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.089159" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit effort="150" velocity="3.14159" lower="-6.28319" upper="6.28319"/>
  </joint>
  <link name="forearm_link">
    <!-- cylinder along the DH x axis, 0.392 m long, radius 0.04 m -->
    <inertial><origin xyz="-0.24225 0 0.0265" rpy="0 0 0"/><mass value="2.33"/>
      <inertia ixx="0.001864" ixy="0" ixz="0" iyy="0.0307684" iyz="0" izz="0.0307684"/></inertial>
    <visual><origin xyz="-0.24225 0 0.0265" rpy="0 1.5708 0"/><geometry><cylinder radius="0.04" length="0.392"/></geometry></visual>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="150" velocity="3.14159" lower="-6.28319" upper="6.28319"/>
  </joint>
  <link name="wrist_1_link">
    <!-- cylinder along the DH z axis, 0.12 m long, radius 0.045 m -->
    <inertial><origin xyz="0 -0.01634 0.10735" rpy="1.5708 0 0"/><mass value="1.219"/>
      <inertia ixx="0.00207992" ixy="0" ixz="0" iyy="0.00207992" iyz="0" izz="0.00123424"/></inertial>
    <visual><origin xyz="0 -0.01634 0.10735" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.12"/></geometry></visual>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.39225 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="28" velocity="3.14159" lower="-6.28319" upper="6.28319"/>
  </joint>
  <link name="wrist_2_link">
    <!-- cylinder along the DH z axis, 0.12 m long, radius 0.045 m -->
    <inertial><origin xyz="0 0.01634 0.09285" rpy="-1.5708 0 0"/><mass value="1.219"/>
      <inertia ixx="0.00207992" ixy="0" ixz="0" iyy="0.00207992" iyz="0" izz="0.00123424"/></inertial>
    <visual><origin xyz="0 0.01634 0.09285" rpy="-1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.12"/></geometry></visual>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.10915" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit effort="28" velocity="3.14159" lower="-6.28319" upper="6.28319"/>
  </joint>
  <link name="wrist_3_link">
    <!-- cylinder along the DH z axis, 0.04 m long, radius 0.04 m -->
    <inertial><origin xyz="0 0 0.081141" rpy="0 0 0"/><mass value="0.1879"/>
      <inertia ixx="0.000100213" ixy="0" ixz="0" iyy="0.000100213" iyz="0" izz="0.00015032"/></inertial>
    <visual><origin xyz="0 0 0.081141" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.04"/></geometry></visual>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit effort="28" velocity="3.14159" lower="-6.28319" upper="6.28319"/>
  </joint>
  <link name="flange"/>
  <joint name="wrist_3_link-flange" type="fixed"><parent link="wrist_3_link"/><child link="flange"/><origin xyz="0 0 0.0823" rpy="0 0 0"/></joint>
  <link name="tool0"/>
  <joint name="flange-tool0" type="fixed"><parent link="flange"/><child link="tool0"/></joint>
</robot>
