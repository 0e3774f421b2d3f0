"""A minimal out-of-tree backend: 20 joints that hold a pose, published on
``/feedback/joint`` at ``rate`` Hz on the wall clock.

A real one would read and write its motors in the same thread (or run the project's
controller core over a ``Plant``: docs/backends.md). Everything else it does not
provide the gateway answers as unavailable, by name.
"""

from __future__ import annotations

import threading
from typing import Annotated, Literal

import msgspec

from gateway.plugins import BackendPlugin
from gateway.provider import Backend, Hub
from schemas import JOINT_NAMES, Header, JointState, Time


class Options(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``-o rate=50 -o pose=0.3``, or the same keys in ``--backend-config FILE.yaml``."""

    rate: Annotated[float, msgspec.Meta(gt=0, le=1000)] = 20.0  # Hz of /feedback/joint
    pose: Annotated[float, msgspec.Meta(ge=-3.14, le=3.14)] = 0.0  # rad, every joint


class HoldingBackend(Backend):
    """The 20 joints, standing still at ``options.pose``."""

    name = "example"
    clock: Literal["sim", "wall"] = "wall"
    provides = frozenset({"/feedback/joint"})

    def __init__(self, options: Options) -> None:
        self.options = options
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="example-backend", daemon=True)

    def start(self, hub: Hub) -> None:
        super().start(hub)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)

    def _run(self) -> None:
        n = len(JOINT_NAMES)
        period = 1.0 / self.options.rate
        while not self._stop.wait(period):
            self.hub.publish(
                "/feedback/joint",
                JointState(
                    header=Header(stamp=Time.now()),
                    name=list(JOINT_NAMES),
                    position=[self.options.pose] * n,
                    velocity=[0.0] * n,
                    effort=[0.0] * n,
                ),
            )


plugin = BackendPlugin(
    build=HoldingBackend,
    options=Options,
    summary="an example: 20 joints holding a pose (examples/backend_plugin)",
)
