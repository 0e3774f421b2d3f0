"""The simulated robot's cameras (section 5): six cameras, 16 topics and 2 sim extras.

:mod:`.rig` says where the cameras are and what they publish, :mod:`.calibration` what
their images mean, :mod:`.render` draws them, :mod:`.process` and :mod:`.publish` run in
a renderer process of their own, and :class:`SimCameras` starts that process and feeds
it the simulation's state.
"""

from gateway.robot.cameras import RIG, TOPICS, CameraConfigError, CameraSpec, Rig, parse_overrides

from .provider import CamerasUnavailable, SimCameras

__all__ = [
    "RIG",
    "TOPICS",
    "CameraConfigError",
    "CameraSpec",
    "CamerasUnavailable",
    "Rig",
    "SimCameras",
    "parse_overrides",
]
