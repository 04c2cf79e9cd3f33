# SPDX-License-Identifier: Apache-2.0
"""The three nodes of one closed-loop run in sim-time lockstep, each with one --params-file.

    ros2 launch friction_servo_ros closed_loop.launch.py [params_file:=<yaml>] [duration:=5.0]
                                                         [composed:=true]

The plant, trajectory and controller nodes share the --params-file (default: the paper's RBF
case, config/nn.yaml). The plant ends the run after ``duration`` seconds of sim time (0: run
until stopped; ``duration:=2`` works as well as ``duration:=2.0``). With ``composed:=true`` the
three nodes run in one process (``servo_loop``), about four times as fast in lockstep.

The launch ends with the run: when the plant (or ``servo_loop``) ends it, the other nodes are
stopped and launch exits 0. A node of the loop that exits with a non-zero status (a bad
parameter: status 2) ends the launch as a failure, with that status in the log: launch's exit
status is then 1, the only failure status it has.
"""
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, RegisterEventHandler
from launch.conditions import IfCondition, UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "friction_servo_ros"


def end_the_launch(ends_the_run: bool):
    """Say what a node's exit means for the launch.

    A failure for any node, the end for the one that owns the run.
    """
    def on_exit(event, context):
        if context.is_shutdown:            # stopped by the launch itself: no verdict
            return None
        reason = f"{event.process_name} exited with status {event.returncode}"
        if event.returncode:
            raise RuntimeError(reason)     # launch shuts down and exits 1
        if ends_the_run:
            return [
                LogInfo(msg=f"the run is over: {reason}"),
                EmitEvent(event=Shutdown(reason=reason)),
            ]
        return None
    return on_exit


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    default_params = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "nn.yaml"])
    duration = {"duration": LaunchConfiguration("duration")}
    separate = UnlessCondition(LaunchConfiguration("composed"))
    plant = Node(package=PACKAGE, executable="plant_node", name="plant",
                 parameters=[params_file, duration], output="screen", condition=separate)
    # No name=: a __node remap would rename every node of the process.
    servo_loop = Node(package=PACKAGE, executable="servo_loop", parameters=[params_file, duration],
                      output="screen", condition=IfCondition(LaunchConfiguration("composed")))
    others = [
        Node(package=PACKAGE, executable="controller_node", name="controller",
             parameters=[params_file], output="screen", condition=separate),
        Node(package=PACKAGE, executable="trajectory_node", name="trajectory",
             parameters=[params_file], output="screen", condition=separate),
    ]
    nodes = others + [plant, servo_loop]
    handlers = [RegisterEventHandler(OnProcessExit(target_action=node,
                                                   on_exit=end_the_launch(node not in others)))
                for node in nodes]
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="--params-file for all three nodes"),
        DeclareLaunchArgument("duration", default_value="0.0",
                              description="sim seconds after which the plant ends the run"),
        DeclareLaunchArgument("composed", default_value="false",
                              description="the three nodes in one process (servo_loop)"),
        *handlers,
        *nodes,
    ])
