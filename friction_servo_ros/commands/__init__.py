"""Command-line entry points that run studies and experiments on top of the other layers."""
