<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>friction_servo_ros</name>
  <version>0.1.0</version>
  <description>
    A simulated servo axis with LuGre and static friction models and the adaptive friction
    compensation of Ge, Lee and Ren (2001): plant, trajectory and controller nodes with live
    parameters, deterministic sim-time lockstep, and the paper's simulation study.
  </description>
  <maintainer email="maintainers@users.noreply.frictionservoros.example">friction_servo_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the arm's rigid-body dynamics from its URDF (core/rigid_body.py) -->
  <exec_depend>pinocchio</exec_depend>
  <!-- mcap and mcap-ros2-support (recording, replay, analysis) have no rosdep key: pip
       installs them (README, "On a ROS 2 install"); setup.py declares them, and dask.s
       distributed and pyarrow (the robustness study). numba is optional (the "fast" extra). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <!-- a ROS_DOMAIN_ID per test process and per composed run (test/ros_harness.py) -->
  <test_depend>domain_coordinator</test_depend>
  <!-- rosbags (an independent bag reader for the tests) has no rosdep key either: pip. -->
  <!-- robots' URDFs the package was not written for (test/test_other_robots.py) -->
  <test_depend>example-robot-data</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
