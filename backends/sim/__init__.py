"""The embedded MuJoCo simulation of the robot."""

from .backend import SimBackend

__all__ = ["SimBackend"]
