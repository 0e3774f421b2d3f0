"""A live Foxglove view of a gateway, without ROS: a Foxglove WebSocket server fed over
Zenoh (``rgw view``).

Every topic the gateway puts on (those ``rgw record`` records, cameras included) is a
JSON channel under its own name with its JSON Schema, for plots and raw messages:
``/feedback/joint_sim.position[3]`` plots a joint. Beside them, Foxglove's own types
for its 3D and image panels:

* ``/tf`` (``foxglove.FrameTransforms``) from the gateway's ``tf`` and ``tf_static``
  (tf2_msgs/TFMessage structure), the static frames sent again every second so that a
  panel opened late has them;
* ``/robot_description`` (std_msgs/String with the URDF, from
  ``_gateway/robot_description``), again every two seconds: the 3D panel's URDF layer
  (source: topic) draws the robot, moved by ``/tf``;
* ``/foxglove/laser_scan/front|rear`` (``foxglove.LaserScan``) in their lidar frames;
* ``/foxglove/odom`` (``foxglove.PoseInFrame``) in ``odom``, ``/foxglove/chassis_pose``
  in ``map``, ``/foxglove/ground_truth`` (a simulator's) in ``world``;
* when the gateway publishes them (``_gateway/info.topics``): ``/foxglove/map``
  (``foxglove.Grid`` in ``map``, RGBA: occupied black, free white, unknown grey) from
  ``/map``, and ``/foxglove/path`` (``foxglove.PosesInFrame``) from the navigation's
  ``_gateway/navigation/path``: the 3D panel draws both; ``/map``,
  ``/_gateway/navigation`` and the rest of the gateway's own topics are JSON channels too;
* ``/foxglove/log`` (``foxglove.Log``): ``_gateway/events``;
* cameras as ``foxglove.RawImage`` / ``foxglove.CompressedImage`` under
  ``/foxglove<camera topic>``.

Zenoh keys are subscribed only while a Foxglove client subscribes to a channel they
feed, so a camera is transferred (and, with matching-aware publishers, rendered) only
while someone watches it. Times are the gateway's clock (simulation time for a
simulator). Serves on loopback unless told otherwise.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Final

import foxglove
import msgspec
import numpy as np
import zenoh
from foxglove import channels as fch
from foxglove import messages as fm
from foxglove.websocket import ServerListener

from schemas import MESSAGES, GatewayInfo, gateway_topic

from ..record.channels import ChannelSpec, available
from ..record.recorder import SimClock, stamp_ns
from ..transport.keys import gateway_key, key_of

log = logging.getLogger("robot_gateway.view")

DEFAULT_PORT: Final = 8765
_LEVELS: Final = {
    "debug": fm.LogLevel.Debug,
    "info": fm.LogLevel.Info,
    "warning": fm.LogLevel.Warning,
    "error": fm.LogLevel.Error,
    "fatal": fm.LogLevel.Fatal,
}


def _ts(ns: int) -> fm.Timestamp:
    return fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _pose(p: dict[str, Any]) -> fm.Pose:
    pos, q = p.get("position", {}), p.get("orientation", {})
    return fm.Pose(
        position=fm.Vector3(x=pos.get("x", 0.0), y=pos.get("y", 0.0), z=pos.get("z", 0.0)),
        orientation=fm.Quaternion(
            x=q.get("x", 0.0), y=q.get("y", 0.0), z=q.get("z", 0.0), w=q.get("w", 1.0)
        ),
    )


def frame_transforms(msg: dict[str, Any]) -> fm.FrameTransforms:
    """A tf2_msgs/TFMessage (as a dict) as foxglove.FrameTransforms."""
    out = []
    for t in msg.get("transforms", []):
        h = t.get("header", {})
        st = h.get("stamp", {})
        tr = t.get("transform", {})
        v, q = tr.get("translation", {}), tr.get("rotation", {})
        out.append(
            fm.FrameTransform(
                timestamp=fm.Timestamp(st.get("sec", 0), st.get("nanosec", 0)),
                parent_frame_id=h.get("frame_id", ""),
                child_frame_id=t.get("child_frame_id", ""),
                translation=fm.Vector3(x=v.get("x", 0.0), y=v.get("y", 0.0), z=v.get("z", 0.0)),
                rotation=fm.Quaternion(
                    x=q.get("x", 0.0), y=q.get("y", 0.0), z=q.get("z", 0.0), w=q.get("w", 1.0)
                ),
            )
        )
    return fm.FrameTransforms(transforms=out)


#: RGBA of an occupancy value: unknown (-1), free (0), occupied (100, and between)
_UNKNOWN, _FREE, _OCCUPIED = (128, 128, 128, 160), (255, 255, 255, 255), (0, 0, 0, 255)


def occupancy_grid(msg: dict[str, Any], ns: int) -> fm.Grid:
    """A nav_msgs/OccupancyGrid (as a dict) as foxglove.Grid, one RGBA cell per cell."""
    info = msg.get("info", {})
    w, h = int(info.get("width", 0)), int(info.get("height", 0))
    cells = np.asarray(msg.get("data", []), dtype=np.int16)
    if cells.size != w * h:
        raise ValueError(f"the grid has {cells.size} cells, width x height is {w * h}")
    rgba = np.empty((cells.size, 4), dtype=np.uint8)
    rgba[:] = _UNKNOWN
    rgba[cells == 0] = _FREE
    rgba[cells > 0] = _OCCUPIED
    rgba[(cells > 0) & (cells < 65)] = (160, 160, 160, 255)  # likely free, not sure
    res = float(info.get("resolution", 0.05))
    return fm.Grid(
        timestamp=_ts(ns),
        frame_id=msg.get("header", {}).get("frame_id") or "map",
        pose=_pose(info.get("origin", {})),
        column_count=w,
        cell_size=fm.Vector2(x=res, y=res),
        row_stride=4 * w,
        cell_stride=4,
        fields=[
            fm.PackedElementField(name=c, offset=i, type=fm.PackedElementFieldNumericType.Uint8)
            for i, c in enumerate(("red", "green", "blue", "alpha"))
        ],
        data=rgba.tobytes(),
    )


def poses_in_frame(msg: dict[str, Any], ns: int) -> fm.PosesInFrame:
    """A nav_msgs/Path (as a dict) as foxglove.PosesInFrame."""
    return fm.PosesInFrame(
        timestamp=_ts(ns),
        frame_id=msg.get("header", {}).get("frame_id") or "map",
        poses=[_pose(p.get("pose", {})) for p in msg.get("poses", [])],
    )


def laser_scan(msg: dict[str, Any], ns: int) -> fm.LaserScan:
    return fm.LaserScan(
        timestamp=_ts(ns),
        frame_id=msg.get("header", {}).get("frame_id", ""),
        pose=fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=fm.Quaternion(w=1.0)),
        start_angle=msg.get("angle_min", 0.0),
        end_angle=msg.get("angle_max", 0.0),
        ranges=[r if r is not None else float("inf") for r in msg.get("ranges", [])],
        intensities=list(msg.get("intensities", [])),
    )


class FoxgloveView(ServerListener):
    """A Foxglove WebSocket server on ``host:port`` showing the gateway of ``info``
    reached through ``session``. ``port=0`` picks a free port (see ``port``)."""

    def __init__(
        self,
        session: zenoh.Session,
        info: GatewayInfo,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
    ) -> None:
        self.session = session
        self.info = info
        self.ns = info.namespace
        self.sim = info.clock == "sim"
        self.clock = SimClock()
        self.ctx = foxglove.Context()
        self._lock = threading.Lock()
        self._subs: dict[str, Any] = {}  # zenoh key -> subscriber
        self._wanted: dict[str, int] = {}  # zenoh key -> number of channels watching
        self._feeds: dict[int, list[str]] = {}  # foxglove channel id -> zenoh keys
        self._sinks: dict[str, list[Callable[[dict[str, Any] | None, bytes, int], None]]] = {}
        self._static: dict[str, Any] = {}  # child frame -> static transform (dict)
        self._urdf = ""
        self._stop = threading.Event()
        self._enc = msgspec.json.Encoder()
        self._declare()
        self.server = foxglove.start_server(
            name=f"robot-gateway{' ' + self.ns if self.ns else ''}",
            host=host,
            port=port,
            context=self.ctx,
            server_listener=self,
        )
        self.port: int = self.server.port
        self._clock_sub = (
            session.declare_subscriber(key_of("clock", self.ns), self._on_clock)
            if self.sim
            else None
        )
        self._thread = threading.Thread(target=self._repeat, name="rgw-view", daemon=True)
        self._thread.start()

    # --- channels ------------------------------------------------------------------------

    def _feed(self, channel: Any, key: str, fn: Callable[[Any, bytes, int], None]) -> None:
        self._feeds.setdefault(channel.id(), []).append(key)
        self._sinks.setdefault(key, []).append(fn)

    def _declare(self) -> None:
        ctx = self.ctx
        for spec in available(self.info).values():
            if spec.kind != "tf":  # the frame tree is /tf below, in Foxglove's own type
                self._json_channel(spec)
        self.tf = fch.FrameTransformsChannel("/tf", context=ctx)
        self._feed(self.tf, "tf", lambda m, _b, t: self.tf.log(frame_transforms(m), log_time=t))
        self._feed(self.tf, "tf_static", lambda m, _b, t: self._on_static(m, t))
        self.description = foxglove.Channel(
            "/robot_description",
            schema=foxglove.Schema(
                name="std_msgs/msg/String",
                encoding="jsonschema",
                data=b'{"type":"object","properties":{"data":{"type":"string"}}}',
            ),
            message_encoding="json",
            context=ctx,
        )
        self.log = fch.LogChannel("/foxglove/log", context=ctx)
        self._feed(self.log, "_gateway/events", self._on_event)
        for side in ("front", "rear"):
            sc = fch.LaserScanChannel(f"/foxglove/laser_scan/{side}", context=ctx)
            self._feed(sc, f"laser_scan/{side}", self._scan_to(sc))
        poses = [("feedback/odom", "odom"), ("feedback/chassis_pose", "map")]
        if "_sim/ground_truth" in self.info.topics:
            poses.append(("_sim/ground_truth", "world"))
        for name, frame in poses:
            pc = fch.PoseInFrameChannel(f"/foxglove/{name.split('/')[-1]}", context=ctx)
            self._feed(pc, name, self._pose_to(pc, frame))
        self._own_channels()
        for spec in available(self.info).values():
            if spec.qos == "image":
                self._image_channel(spec)

    def _own_channels(self) -> None:
        """The gateway's own topics (``/map``, ``_gateway/navigation``, ...) as JSON
        channels, and the map and the path in Foxglove's types for the 3D panel."""
        have = set(available(self.info))
        for name in self.info.topics:
            g = gateway_topic(name)
            topic = "/" + name.lstrip("/")
            if g is None or topic in have:
                continue  # the frame tree, the clock and the events are channels already
            self._json_channel(
                ChannelSpec(topic, name.lstrip("/"), "pub", g.type, MESSAGES[g.type])
            )
        if "/map" in self.info.topics:
            grid = fch.GridChannel("/foxglove/map", context=self.ctx)
            self._feed(grid, "map", lambda m, _b, t: grid.log(occupancy_grid(m, t), log_time=t))
        if "_gateway/navigation/path" in self.info.topics:
            path = fch.PosesInFrameChannel("/foxglove/path", context=self.ctx)
            self._feed(
                path,
                "_gateway/navigation/path",
                lambda m, _b, t: path.log(poses_in_frame(m, t), log_time=t),
            )

    @staticmethod
    def _scan_to(ch: Any) -> Callable[[Any, bytes, int], None]:
        def fn(m: Any, _data: bytes, t: int) -> None:
            ch.log(laser_scan(m, t), log_time=t)

        return fn

    @staticmethod
    def _pose_to(ch: Any, frame: str) -> Callable[[Any, bytes, int], None]:
        def fn(m: Any, _data: bytes, t: int) -> None:
            p = m["pose"]
            ch.log(
                fm.PoseInFrame(
                    timestamp=_ts(t),
                    frame_id=m.get("header", {}).get("frame_id") or frame,
                    pose=_pose(p.get("pose", p)),  # Odometry or PoseStamped
                ),
                log_time=t,
            )

        return fn

    def _json_channel(self, spec: ChannelSpec) -> None:
        ch = foxglove.Channel(
            spec.topic,
            schema=foxglove.Schema(
                name=spec.schema_name, encoding="jsonschema", data=spec.schema()
            ),
            message_encoding="json",
            context=self.ctx,
            metadata=spec.metadata(),
        )
        self._feed(ch, spec.key, lambda _m, data, t: ch.log(data, log_time=t))

    def _image_channel(self, spec: ChannelSpec) -> None:
        topic = "/foxglove" + spec.topic
        if spec.schema_name.endswith("CompressedImage"):
            cc = fch.CompressedImageChannel(topic, context=self.ctx)
            self._feed(
                cc,
                spec.key,
                lambda m, _b, t: cc.log(
                    fm.CompressedImage(
                        timestamp=_ts(t),
                        frame_id=m.get("header", {}).get("frame_id", ""),
                        data=m.get("data", b""),
                        format=m.get("format", "jpeg"),
                    ),
                    log_time=t,
                ),
            )
        else:
            rc = fch.RawImageChannel(topic, context=self.ctx)
            self._feed(
                rc,
                spec.key,
                lambda m, _b, t: rc.log(
                    fm.RawImage(
                        timestamp=_ts(t),
                        frame_id=m.get("header", {}).get("frame_id", ""),
                        width=m.get("width", 0),
                        height=m.get("height", 0),
                        encoding=m.get("encoding", ""),
                        step=m.get("step", 0),
                        data=m.get("data", b""),
                    ),
                    log_time=t,
                ),
            )

    # --- Foxglove's listener: subscribe on Zenoh only while watched ----------------------

    def on_subscribe(self, client: Any, channel: Any) -> None:
        for key in self._feeds.get(channel.id, []):
            with self._lock:
                self._wanted[key] = self._wanted.get(key, 0) + 1
                if key not in self._subs:
                    self._subs[key] = self.session.declare_subscriber(
                        key_of(key, self.ns), self._on_sample(key)
                    )

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        for key in self._feeds.get(channel.id, []):
            with self._lock:
                n = self._wanted.get(key, 0) - 1
                self._wanted[key] = max(0, n)
                if n <= 0 and key in self._subs:
                    self._subs.pop(key).undeclare()

    # --- samples -------------------------------------------------------------------------

    def _now(self) -> int:
        return self.clock.at(time.monotonic_ns()) if self.sim else time.time_ns()

    def _on_clock(self, sample: zenoh.Sample) -> None:
        try:
            c = msgspec.msgpack.decode(sample.payload.to_bytes())["clock"]
            self.clock.on_clock(c["sec"] * 1_000_000_000 + c["nanosec"], time.monotonic_ns())
        except Exception:
            pass

    def _on_sample(self, key: str) -> Callable[[zenoh.Sample], None]:
        def on(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            try:
                if payload[:1] in (b"{", b"["):
                    obj, data = msgspec.json.decode(payload), payload
                else:
                    obj = msgspec.msgpack.decode(payload)
                    data = self._enc.encode(obj)
            except msgspec.DecodeError:
                return
            now = self._now()
            own = stamp_ns(obj)
            t = own if own and abs(own - now) < 1_000_000_000 else now
            for fn in self._sinks.get(key, []):
                try:
                    fn(obj, data, t)
                except Exception:
                    log.debug("view: %s: a message did not convert", key, exc_info=True)

        return on

    def _on_event(self, m: dict[str, Any], _data: bytes, t: int) -> None:
        self.log.log(
            fm.Log(
                timestamp=_ts(t),
                level=_LEVELS.get(m.get("level", "info"), fm.LogLevel.Info),
                message=m.get("message", ""),
                name=m.get("source", ""),
                file=m.get("code", ""),
            ),
            log_time=t,
        )

    def _on_static(self, m: dict[str, Any], t_ns: int) -> None:
        for t in m.get("transforms", []):
            self._static[t.get("child_frame_id", "")] = t
        self.tf.log(frame_transforms(m), log_time=t_ns)

    def _repeat(self) -> None:
        """Static frames every second, the URDF every two: late panels get them too."""
        k = 0
        while not self._stop.wait(1.0):
            if self._static:
                self.tf.log(
                    frame_transforms({"transforms": list(self._static.values())}),
                    log_time=self._now(),
                )
            if k % 2 == 0:
                self._send_description()
            k += 1

    def _send_description(self) -> None:
        if not self._urdf:
            try:
                replies = self.session.get(
                    gateway_key("robot_description", self.ns) + "?encoding=json", timeout=1.0
                )
                for r in replies:
                    if r.ok is not None:
                        body = msgspec.json.decode(r.ok.payload.to_bytes())
                        self._urdf = body.get("data", "") if isinstance(body, dict) else ""
            except Exception:
                return
        if self._urdf:
            self.description.log({"data": self._urdf}, log_time=self._now())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        with self._lock:
            for s in self._subs.values():
                s.undeclare()
            self._subs.clear()
        if self._clock_sub is not None:
            self._clock_sub.undeclare()
        self.server.stop()

    def __enter__(self) -> FoxgloveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
