# SPDX-License-Identifier: Apache-2.0
"""``servo_loop``: the plant, trajectory and controller nodes in one process.

    servo_loop [--record BAG_DIR] [--force-source] [--ros-args ...]

This is ROS 2 manual composition, optionally with the recorder. The nodes are those of
plant_node, trajectory_node and controller_node, with their names, parameters, services and
topics, here in one context and on one executor. Their messages to one another stay in the
process (Fast DDS delivers between the endpoints of one participant without a transport, and
matches them as they are created), so no cycle waits for a thread of another process to wake
up: lockstep runs about four times as fast as with three processes
(test/benchmark_lockstep.py). Other processes still see every topic, but each message then
also goes out over the transport, which costs most of that gain: ``--record`` records in the
process instead (the recorder node, ``output`` = BAG_DIR), and the bag is complete when the
plant ends the run. ``--force-source`` composes force_source_node in place of the controller
and the trajectory: the open-loop force experiment of ``identify``, in one process.

``--params-file`` works as for the single executables (a section applies to the node it names,
``/**`` to all); ``-p NAME:=VALUE`` sets NAME on every node of the process that declares it,
which for the common parameters (rate, lockstep, executor, joint_name, ...) keeps the nodes
consistent. The nodes share one executor, so an ``executor`` that differs between them is
refused.
"""
from __future__ import annotations

import argparse
import sys

from rclpy.utilities import remove_ros_args

from .controller_node import ControllerNode
from .force_source_node import ForceSourceNode
from .plant_node import PlantNode
from .recorder_node import RecorderNode
from .spin import run
from .trajectory_node import TrajectoryNode

# Subscribers first: the plant's first state then finds every one of them matched.
NODES = (ControllerNode, TrajectoryNode, PlantNode)
FORCE_NODES = (ForceSourceNode, PlantNode)


def main(args=None) -> int:
    args = list(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(prog="servo_loop", description=__doc__.split("\n\n")[0])
    parser.add_argument("--record", metavar="BAG_DIR",
                        help="record the run into this bag directory (it must not exist)")
    parser.add_argument("--force-source", action="store_true",
                        help="force_source_node in place of the controller and the trajectory")
    options = parser.parse_args(remove_ros_args(args)[1:])
    nodes = FORCE_NODES if options.force_source else NODES
    if options.record is None:
        return run(*nodes, args=args)
    # The recorder after the controller and the trajectory, to subscribe with the types they
    # publish (a group effort /command), and before the plant, whose first state it must get.
    recorded = (*nodes[:-1], RecorderNode, nodes[-1])
    return run(*recorded, args=[*args, "--ros-args", "-p", f"output:={options.record}"])


if __name__ == "__main__":
    sys.exit(main())
