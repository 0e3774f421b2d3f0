"""What the gateway drives: the narrow :class:`Backend` interface and its implementations."""

from .base import Backend, GoalHandle, Hub, NullBackend, Provider, Unavailable

BACKENDS = {"none": NullBackend}

__all__ = ["BACKENDS", "Backend", "GoalHandle", "Hub", "NullBackend", "Provider", "Unavailable"]
