"""Recording runs to rosbag2-compatible MCAP, and reading them back; no ROS client library."""
