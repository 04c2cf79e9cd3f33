"""ros2 launch friction_servo_ros closed_loop.launch.py [params_file:=<yaml>] [duration:=5.0]
                                                        [composed:=true]

The plant, trajectory and controller nodes of one closed-loop run in sim-time lockstep, each
with the same --params-file (default: the paper's RBF case, config/nn.yaml). The plant ends the
run after ``duration`` seconds of sim time (0: run until stopped). With ``composed:=true`` the
three nodes run in one process (``servo_loop``), about four times as fast in lockstep.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = "friction_servo_ros"


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    default_params = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "nn.yaml"])
    duration = {"duration": LaunchConfiguration("duration")}
    separate = UnlessCondition(LaunchConfiguration("composed"))
    nodes = [
        Node(package=PACKAGE, executable="controller_node", name="controller",
             parameters=[params_file], output="screen", condition=separate),
        Node(package=PACKAGE, executable="trajectory_node", name="trajectory",
             parameters=[params_file], output="screen", condition=separate),
        Node(package=PACKAGE, executable="plant_node", name="plant",
             parameters=[params_file, duration], output="screen", condition=separate),
        # No name=: a __node remap would rename every node of the process.
        Node(package=PACKAGE, executable="servo_loop", parameters=[params_file, duration],
             output="screen", condition=IfCondition(LaunchConfiguration("composed"))),
    ]
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="--params-file for all three nodes"),
        DeclareLaunchArgument("duration", default_value="0.0",
                              description="sim seconds after which the plant ends the run"),
        DeclareLaunchArgument("composed", default_value="false",
                              description="the three nodes in one process (servo_loop)"),
        *nodes,
    ])
