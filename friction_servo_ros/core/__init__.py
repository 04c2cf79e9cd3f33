# SPDX-License-Identifier: Apache-2.0
"""The algorithms, free of ROS: friction, plant, references, regressors, the laws, the loop."""
