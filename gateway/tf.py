"""The frame tree on Zenoh: ``tf``, ``tf_static`` and ``_gateway/robot_description``.

The gateway publishes, as tf2_msgs/TFMessage (``schemas.TFMessage``: ``{transforms:
[{header: {stamp, frame_id}, child_frame_id, transform: {translation, rotation}}]}``):

* ``tf``: each movable joint's transform (parent link to child link), from the latest
  ``/feedback/joint`` and the hands' and grippers' states, and ``odom`` to
  ``base_footprint`` from ``/feedback/odom``, at a steady rate (default 50 Hz) on a
  thread of its own: the 1 kHz loop only hands over a reference to the message it
  publishes anyway;
* ``tf_static``: the fixed frames (sensors, cameras, tool tips, ``base_link``) once at
  start and again every second, as Zenoh has no latching (the ROS bridge makes it
  ``transient_local``);
* ``_gateway/robot_description`` (queryable): std_msgs/String with the URDF.

Stamps are the backend clock (simulation time for the simulator).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Final

import msgspec
import numpy as np
from scipy.spatial.transform import Rotation

from schemas import (
    HAND_JOINTS,
    Header,
    Quaternion,
    String,
    TFMessage,
    Time,
    Transform,
    TransformStamped,
    Vector3,
)

from .robot import parts
from .robot.urdf import FrameTree, urdf
from .transport import Node
from .transport.keys import gateway_key

log = logging.getLogger("robot_gateway.tf")

TF: Final = "/tf"
EXTRA_TTL_S: Final = 0.5  # a provider's transform not renewed for this long is dropped
TF_STATIC: Final = "/tf_static"
#: topics the frame tree reads (plain names)
READS: Final = frozenset(
    {"/feedback/joint", "/feedback/odom"}
    | {f"/feedback/{k}/{s}" for k in ("hand", "gripper") for s in ("left", "right")}
)
_HAND_SUFFIX: Final = {h[0]: h[1] for h in parts.HAND}


def _tf(parent: str, child: str, stamp: Time, t: Any, q: Any) -> TransformStamped:
    """The pose of ``child`` in ``parent``: translation ``t`` (m), quaternion ``q`` (x y z w)."""
    return TransformStamped(
        header=Header(stamp=stamp, frame_id=parent),
        child_frame_id=child,
        transform=Transform(
            translation=Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
            rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
    )


class TfPublisher:
    """Publishes the frame tree of ``tree`` on ``node``, stamped by ``clock``."""

    def __init__(
        self, node: Node, tree: FrameTree, clock: Callable[[], Time], rate: float = 50.0
    ) -> None:
        if not 1.0 <= rate <= 1000.0:
            raise ValueError(f"tf rate must be in [1, 1000] Hz, got {rate}")
        self.node = node
        self.tree = tree
        self.clock = clock
        self.period = 1.0 / rate
        self.urdf = urdf(tree=tree)
        self._latest: dict[str, Any] = {}
        self._movable = tree.movable
        self._by_name = {j.name: j for j in self._movable}
        # every movable joint at once: T = T_origin · (Rot(axis, q) or Trans(axis q))
        mv = self._movable
        self._origin = Rotation.from_quat([j.quat for j in mv], scalar_first=True)
        self._t0 = np.array([j.xyz for j in mv], dtype=float)
        self._axes = np.array([j.axis for j in mv], dtype=float)
        self._revolute = np.array([j.kind == "revolute" for j in mv], dtype=float)
        self._enc = msgspec.msgpack.Encoder()
        self._extra: dict[str, tuple[float, TransformStamped]] = {}
        self._extra_lock = threading.Lock()
        self._pub = node.publisher(TF, "state")
        self._static_pub = node.publisher(TF_STATIC, "state")
        node.queryable(
            gateway_key("robot_description", node.namespace),
            lambda q, _p, fmt: node.reply(q, String(data=self.urdf), fmt),
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rgw-tf", daemon=True)
        self._thread.start()

    def observe(self, name: str, msg: Any) -> None:
        """Called with every message the gateway publishes: keep the ones it needs."""
        if name in READS:
            self._latest[name] = msg

    def add(self, msg: Any) -> None:
        """Transforms a provider publishes on ``/tf`` (the navigation stack's ``map`` ->
        ``odom``): merged into the tree's own messages while fresh (``EXTRA_TTL_S``), so a
        reader gets one message with the whole tree."""
        now = time.monotonic()
        with self._extra_lock:
            for t in msg.transforms:
                self._extra[t.child_frame_id] = (now, t)

    # --- the thread ----------------------------------------------------------------------

    def _run(self) -> None:
        k = 0
        every = max(1, round(1.0 / self.period))
        while not self._stop.is_set():
            try:
                if k % every == 0:
                    self._static_pub.put_bytes(self._enc.encode(self.static()))
                msg = self.moving()
                if msg.transforms:
                    self._pub.put_bytes(self._enc.encode(msg))
            except Exception:  # never let a bad message stop the tree
                log.exception("tf: publishing the frame tree failed")
            k += 1
            self._stop.wait(self.period)

    def static(self) -> TFMessage:
        stamp = self.clock()
        out = []
        for j in self.tree.fixed:
            t, q = self.tree.transform(j, 0.0)
            out.append(_tf(j.parent, j.child, stamp, t, q))
        return TFMessage(transforms=out)

    def positions(self) -> dict[str, float]:
        """Every movable joint's value from the latest states (0 where none came)."""
        q: dict[str, float] = {}
        js = self._latest.get("/feedback/joint")
        if js is not None:
            q.update(zip(js.name, js.position, strict=False))
        for side in ("left", "right"):
            hs = self._latest.get(f"/feedback/hand/{side}")
            if hs is not None:
                for n, pct in zip(hs.name or HAND_JOINTS, hs.position, strict=False):
                    suffix = _HAND_SUFFIX.get(n)
                    j = self._by_name.get(f"{side}_hand_{suffix}")
                    if j is not None:
                        q[j.name] = j.lower + pct / 100.0 * (j.upper - j.lower)
            gs = self._latest.get(f"/feedback/gripper/{side}")
            if gs is not None and gs.position:
                q[f"{side}_gripper_finger_a"] = (1.0 - gs.position[0] / 100.0) * parts.FINGER_OPEN
        for j in self._movable:  # followers: distal phalanges, the second finger
            if j.mimic is not None and j.mimic[0] in q:
                lead, mult, off = j.mimic
                q[j.name] = off + mult * q[lead]
        return q

    def moving(self) -> TFMessage:
        js = self._latest.get("/feedback/joint")
        stamp = js.header.stamp if js is not None else self.clock()
        out = []
        if js is not None:
            qd = self.positions()
            q = np.array([qd.get(j.name, 0.0) for j in self._movable])
            rot = self._origin * Rotation.from_rotvec(self._axes * (q * self._revolute)[:, None])
            t = self._t0 + self._origin.apply(self._axes * (q * (1 - self._revolute))[:, None])
            for j, tj, rj in zip(self._movable, t, rot.as_quat(), strict=True):
                out.append(_tf(j.parent, j.child, stamp, tj, rj))
        odom = self._latest.get("/feedback/odom")
        if odom is not None:
            p, o = odom.pose.pose.position, odom.pose.pose.orientation
            out.append(
                _tf(
                    odom.header.frame_id or "odom",
                    odom.child_frame_id or "base_footprint",
                    odom.header.stamp,
                    (p.x, p.y, p.z),
                    (o.x, o.y, o.z, o.w),
                )
            )
        now = time.monotonic()
        with self._extra_lock:
            for child, (t, tf) in list(self._extra.items()):
                if now - t > EXTRA_TTL_S:
                    del self._extra[child]  # its publisher stopped (localization ended)
                else:
                    out.append(tf)
        return TFMessage(transforms=out)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
