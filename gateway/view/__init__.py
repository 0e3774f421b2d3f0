"""Looking at the robot: a live Foxglove view over Zenoh (``rgw view``)."""

from .foxglove_view import DEFAULT_PORT, FoxgloveView

__all__ = ["DEFAULT_PORT", "FoxgloveView"]
