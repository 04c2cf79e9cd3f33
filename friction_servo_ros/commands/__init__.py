# SPDX-License-Identifier: Apache-2.0
"""Command-line entry points that run studies and experiments on top of the other layers."""
