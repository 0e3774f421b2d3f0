"""Where the renderer's time goes, stage by stage (``RGW_CAMERA_PROFILE=SECONDS``).

Each stage adds the wall time it took (``perf_counter``, about 0.1 us a call, so it is
always on); with ``RGW_CAMERA_PROFILE`` set, the renderer logs one line every that many
seconds while it renders and starts over. The stages:

- ``state``: asking the simulation's loop for its state and loading it;
- ``kinematics``: ``mj_kinematics`` and ``mj_camlight`` on the renderer's copy;
- ``scene``: ``mjv_updateScene`` (the geoms to draw, on the CPU);
- ``draw``: ``mjr_render`` (OpenGL; Mesa's software rasteriser without a GPU);
- ``read``: ``mjr_readPixels`` (OpenGL finishes drawing and copies the pixels out);
- ``convert``: rows top first, depth to metres, then to millimetres (numpy);
- ``encode``: the message (``sensor_msgs/Image``: MessagePack of the pixels), the JPEG;
- ``publish``: into the shared-memory pool and ``put``;
- ``idle``: waiting for the next frame due.
"""

from __future__ import annotations

import logging
import time
from typing import Final

log = logging.getLogger("robot_gateway.cameras")

STAGES: Final = (
    "state",
    "kinematics",
    "scene",
    "draw",
    "read",
    "convert",
    "encode",
    "publish",
    "idle",
)


class Profile:
    """Seconds per stage and frames made since the last :meth:`reset`."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.frames: dict[str, int] = {}
        self.since = time.perf_counter()
        self.cpu_since = time.process_time()  # all of the process's threads (llvmpipe's)

    def add(self, stage: str, t0: float) -> float:
        """Count the time since ``t0`` to ``stage``; returns now (the next stage's t0)."""
        now = time.perf_counter()
        self.seconds[stage] += now - t0
        return now

    def frame(self, camera: str) -> None:
        self.frames[camera] = self.frames.get(camera, 0) + 1

    def reset(self) -> None:
        self.__init__()  # type: ignore[misc]

    def summary(self) -> str:
        """One line: frames per second by camera, then ms per rendered frame by stage."""
        wall = max(time.perf_counter() - self.since, 1e-9)
        n = max(sum(self.frames.values()), 1)
        rates = ", ".join(f"{k} {v / wall:.1f} Hz" for k, v in sorted(self.frames.items()))
        busy = sum(v for k, v in self.seconds.items() if k != "idle")
        stages = ", ".join(f"{k} {v / n * 1e3:.1f}" for k, v in self.seconds.items() if k != "idle")
        cpu = time.process_time() - self.cpu_since
        return (
            f"profile over {wall:.1f} s: {rates or 'no frames'}; ms per frame: {stages}; "
            f"busy {busy / wall:.0%} of the wall time, idle {self.seconds['idle'] / wall:.0%}; "
            f"CPU {cpu / n * 1e3:.1f} ms per frame, {cpu / wall:.2f} cores"
        )
