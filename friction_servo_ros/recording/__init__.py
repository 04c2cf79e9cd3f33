# SPDX-License-Identifier: Apache-2.0
"""Recording runs to rosbag2-compatible MCAP, and reading them back; no ROS client library."""
