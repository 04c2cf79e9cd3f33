"""The algorithms, free of ROS: friction, plant, references, regressors, the laws, the loop."""
