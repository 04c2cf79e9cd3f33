# SPDX-License-Identifier: Apache-2.0
"""Adaptive friction compensation of a servo axis (Ge, Lee & Ren 2001) on ROS 2."""
