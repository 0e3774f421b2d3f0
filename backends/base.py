"""The provider port, now in :mod:`gateway.provider`; this name stays for old imports."""

from gateway.provider import Backend, GoalHandle, Hub, NullBackend, Provider, Unavailable

__all__ = ["Backend", "GoalHandle", "Hub", "NullBackend", "Provider", "Unavailable"]
