# SPDX-License-Identifier: Apache-2.0
"""The ROS 2 nodes: parameters, topics and timers around one call into the core per cycle."""
