"""The algorithms, free of ROS: friction models, plant, references, regressors, the law, the loop."""
