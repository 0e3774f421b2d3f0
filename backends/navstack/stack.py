"""The navigation stack of the simulated robot: its state, its data flow, its nodes.

:class:`NavStack` taps the robot's own publications in the gateway (``/feedback/odom``,
``/imu/chassis/refined``, ``/laser_scan/front|rear``: no serialisation, nothing on the
1 kHz loop but a queue put), forwards them from a thread of its own to the estimators'
process (:class:`~.worker.EngineProcess`), and publishes what comes back:
``/feedback/chassis_pose`` (``base_footprint`` in ``map``, at the odometry's 50 Hz while
localization or mapping runs, ruling 14), the ``map`` -> ``odom`` transform on ``/tf``
with it, and ``/map`` (the loaded map, or the one being built) on change and once a
second. It is the :class:`~gateway.supervisor.NodeHost` of ``mapping_node`` and
``localization_node`` (and of the nodes other providers add: ``navigation``); the map
services are in :mod:`.map_ops`; the service providers (:mod:`.map_manager`, :mod:`.mapping_node`,
:mod:`.localization_node`) call its methods. What must survive a restart (the loaded
map) is in ``navstack.json`` beside the maps, written atomically.
"""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np

from gateway.provider import Hub, Provider, Unavailable
from gateway.supervisor import atomic_write, modes_running
from schemas import (
    Header,
    MapMetaData,
    OccupancyGrid,
    Point,
    Pose,
    PoseStamped,
    Quaternion,
    TFMessage,
    Time,
    Transform,
    TransformStamped,
    Vector3,
)

from .engine import covariance3
from .map_ops import MapOps, NavError
from .map_store import GridMap, MapError, MapStore
from .se2 import Pose2, compose, inverse, yaw_of_quaternion
from .worker import EngineError, EngineProcess

__all__ = ["NavError", "NavStack"]

log = logging.getLogger("robot_gateway.navstack")

POSE: Final = "/feedback/chassis_pose"
#: s of robot time without an estimate, localizing, before the stack says it is behind
STALL_S: Final = 1.0
NODES: Final = ("mapping_node", "localization_node")
#: where localization starts on a map it has no pose for, and how unsure it is
START_COVARIANCE: Final = np.diag([0.1**2, 0.1**2, math.radians(5.0) ** 2])
MIN_COVARIANCE: Final = np.diag([0.01**2, 0.01**2, math.radians(0.5) ** 2])


def _yaw_q(yaw: float) -> Quaternion:
    return Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose_msg(p: Pose2) -> Pose:
    return Pose(position=Point(x=p[0], y=p[1]), orientation=_yaw_q(p[2]))


class NavStack(MapOps, Provider):
    provides = frozenset({POSE})
    extra_topics = (("/map", "state"), ("/tf", "state"))

    def __init__(self, map_dir: Path, state_file: Path | None = None) -> None:
        self.store = MapStore(map_dir)
        self.state_file = state_file
        self._lock = threading.RLock()
        self.running: set[str] = set()
        self.localizing = False
        self.mapping = False
        self.map_name: str | None = None  # set_map_name's: for the next start_mapping
        self.building: str | None = None  # the name of the map the running mapping builds
        self.saving: str | None = None
        self.loaded: str | None = None
        self.loaded_grid: GridMap | None = None
        self.load_time = Time()
        self._built: GridMap | None = None
        self._poses: dict[str, Pose2] = {}  # the last estimate on each map
        self._map_odom: Pose2 | None = None
        self._odom: tuple[Time, Pose2] | None = None
        #: localization's health, as the estimators last said (ok, behind, lost)
        self.health = "ok"
        self._estimate_t = 0.0  # robot time of the newest estimate
        self._stalled = False
        self._q: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._map_changed = threading.Event()
        self._stop = threading.Event()
        self._started = threading.Event()
        self._threads: list[threading.Thread] = []
        self.engine: EngineProcess | None = None
        #: nodes other providers run here (``navigation``): name -> (start, stop), each
        #: called with the mode's name and returning what it did, in words
        self.extra_nodes: dict[str, tuple[Callable[[str], str], Callable[[str], str]]] = {}
        #: the estimators' process's ``nav_*`` messages go here (:mod:`.navigator`)
        self.on_nav: Callable[[tuple[Any, ...]], None] | None = None
        self._restore()

    # --- state that survives a restart ----------------------------------------------

    def _restore(self) -> None:
        if self.state_file is None or not self.state_file.exists():
            return
        try:
            name = json.loads(self.state_file.read_text()).get("map")
        except (OSError, ValueError, AttributeError):
            log.warning("ignoring unreadable navigation state %s", self.state_file)
            return
        if isinstance(name, str) and name:
            try:
                self._set_loaded(name, self.store.load(name))
            except (MapError, ValueError) as e:
                log.warning("the last loaded map %r cannot be loaded: %s", name, e)

    def _save_state(self) -> None:
        if self.state_file is not None:
            atomic_write(self.state_file, json.dumps({"map": self.loaded or ""}).encode())

    def _set_loaded(self, name: str, grid: GridMap) -> None:
        self.loaded, self.loaded_grid = name, grid
        self.load_time = self.hub.now() if hasattr(self, "hub") else Time.now()
        self._map_changed.set()

    # --- life -------------------------------------------------------------------------

    def start(self, hub: Hub) -> None:
        super().start(hub)
        if self.loaded:
            self.load_time = hub.now()
        self.engine = EngineProcess(self._on_estimate, self._on_map, on_nav=self._on_nav)
        self.engine.on_health = self._on_health
        for name in (
            "/feedback/odom",
            "/imu/chassis/refined",
            "/laser_scan/front",
            "/laser_scan/rear",
        ):
            hub.tap(name, self._tap(name))
        for target, tname in (
            (self._forward, "navstack-forward"),
            (self._publish_maps, "navstack-map"),
        ):
            t = threading.Thread(target=target, name=tname, daemon=True)
            t.start()
            self._threads.append(t)
        self._started.set()

    def _tap(self, name: str) -> Callable[[Any], None]:
        put = self._q.put

        def tap(msg: Any) -> None:  # in the publisher's thread: the 1 kHz loop
            put((name, msg))

        return tap

    def stop(self) -> None:
        self._stop.set()
        self._started.set()  # a start_node still waiting for the engine gives up now
        self._q.put(("", None))
        self._map_changed.set()
        for t in self._threads:
            t.join(timeout=3)
        if self.engine is not None:
            self.engine.close()

    def _engine(self) -> EngineProcess:
        if not self._started.wait(60) or self.engine is None or self._stop.is_set():
            raise NavError("the navigation stack has not started")
        return self.engine

    # --- data flow --------------------------------------------------------------------

    @property
    def active(self) -> bool:
        return self.localizing or self.mapping

    def _forward(self) -> None:
        while not self._stop.is_set():
            name, msg = self._q.get()
            if msg is None:
                continue
            try:
                self._forward_one(name, msg)
            except Exception:
                log.exception("forwarding %s failed", name)

    def _forward_one(self, name: str, msg: Any) -> None:
        eng = self.engine
        if eng is None:
            return
        t = msg.header.stamp
        ts = t.sec + 1e-9 * t.nanosec
        if name == "/feedback/odom":
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            pose = (p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w))
            eng.send("odom", ts, *pose)
            self._odom = (t, pose)
            self._check_stall(ts)
            mo = self._map_odom
            if self.active and mo is not None:
                self._publish_pose(t, mo, pose)
        elif name == "/imu/chassis/refined":
            eng.send("gyro", ts, msg.angular_velocity.z)
        elif self.active:
            eng.send(
                "scan",
                msg.header.frame_id,
                ts,
                np.asarray(msg.ranges, np.float32),
                msg.angle_min,
                msg.angle_increment,
                msg.range_min,
                msg.range_max,
            )

    def _publish_pose(self, t: Time, map_odom: Pose2, odom: Pose2) -> None:
        base = compose(map_odom, odom)
        self.hub.publish(
            POSE, PoseStamped(header=Header(stamp=t, frame_id="map"), pose=_pose_msg(base))
        )
        x, y, yaw = map_odom
        self.hub.publish(
            "/tf",
            TFMessage(
                transforms=[
                    TransformStamped(
                        header=Header(stamp=t, frame_id="map"),
                        child_frame_id="odom",
                        transform=Transform(translation=Vector3(x=x, y=y), rotation=_yaw_q(yaw)),
                    )
                ]
            ),
        )

    def _on_estimate(self, t: float, pose: Any, cov: Any, map_odom: Any) -> None:
        self._estimate_t = t
        if self._stalled:
            self._stalled = False
            if self.localizing and self.health != "lost":
                self._report("ok", "estimates come again")
        if not self.active:
            return
        self._map_odom = (map_odom[0], map_odom[1], map_odom[2])
        key = self.loaded if self.localizing else None
        if key:
            self._poses[key] = (pose[0], pose[1], pose[2])

    def _on_health(self, state: str, reason: str) -> None:
        """Localization's health changed (:mod:`.localization_health`): said on
        ``_gateway/events``, source ``/feedback/chassis_pose``; a goal running on a lost
        pose fails in the estimators' process, which saw it first."""
        self.health = state
        if self.localizing:
            self._report(state, reason)

    def _check_stall(self, t: float) -> None:
        """The estimators' process itself starved or stopped (what it cannot say): no
        estimate for STALL_S of robot time while odometry comes, localizing."""
        if self._stalled or not self.localizing or self._estimate_t <= 0:
            return
        if t - self._estimate_t > STALL_S:
            self._stalled = True
            self._report(
                "behind",
                f"no estimate for {t - self._estimate_t:.1f} s of robot time: the "
                "estimators fall behind (the pose follows odometry meanwhile)",
            )

    def _report(self, state: str, reason: str) -> None:
        level = "info" if state == "ok" else "warning"
        text = f"localization {state}: {reason}"
        self.hub.report(POSE, f"localization_{state}", text, level=level)

    def _on_nav(self, msg: tuple[Any, ...]) -> None:
        if self.on_nav is not None:
            self.on_nav(msg)

    def _on_map(self, grid: GridMap) -> None:
        if self.mapping:
            self._built = grid
            self._map_changed.set()

    def _publish_maps(self) -> None:
        while not self._stop.is_set():
            self._map_changed.wait(1.0)
            self._map_changed.clear()
            if self._stop.is_set():
                return
            grid = self._built if self.mapping else self.loaded_grid
            if grid is not None:
                try:
                    self.hub.publish("/map", self._grid_msg(grid))
                except Exception:
                    log.exception("publishing the map failed")

    def _grid_msg(self, grid: GridMap) -> OccupancyGrid:
        x, y, _ = grid.origin
        return OccupancyGrid(
            header=Header(stamp=self.hub.now(), frame_id="map"),
            info=MapMetaData(
                map_load_time=self.load_time,
                resolution=grid.resolution,
                width=grid.width,
                height=grid.height,
                origin=Pose(position=Point(x=x, y=y)),
            ),
            data=grid.cells.ravel().tolist(),
        )

    def current_pose(self) -> Pose2 | None:
        """The base's pose in ``map`` now (None when neither localization nor mapping runs)."""
        mo, od = self._map_odom, self._odom
        if not self.active or mo is None or od is None:
            return None
        return compose(mo, od[1])

    # --- nodes (the supervisor's) -----------------------------------------------------

    def hosts(self, node: str) -> bool:
        return node in NODES or node in self.extra_nodes

    def busy(self, node: str) -> str | None:
        if node == "mapping_node" and self.saving:
            return f"mapping_node is saving the map {self.saving!r}"
        return None

    def start_node(self, node: str, mode: str) -> str:
        self._engine()
        with self._lock:
            self.running.add(node)
            if node in self.extra_nodes:
                return self.extra_nodes[node][0](mode)
            if node == "localization_node":
                if self.loaded is None:
                    return (
                        "started localization_node: no map is loaded "
                        "(load_map, then start_localization)"
                    )
                return "started localization_node: " + self._start_localization()
            return "started mapping_node (set_map_name, then start_mapping)"

    def stop_node(self, node: str, mode: str) -> str:
        with self._lock:
            self.running.discard(node)
            if node in self.extra_nodes:
                return self.extra_nodes[node][1](mode)
            if node == "localization_node":
                self._stop_estimators()
                self.localizing = False
                return "stopped localization_node"
            text = "stopped mapping_node"
            if self.mapping:
                self._stop_estimators()
                text += f"; the unfinished map {self.building!r} was discarded"
            self.mapping = False
            self.map_name = self.building = None
            self._built = None
            self._map_changed.set()
            return text

    def require(self, node: str, endpoint: str = "") -> None:
        if node not in self.running:
            where = f"{endpoint}: " if endpoint else ""
            raise Unavailable(
                f"{where}{node} is not running: it runs in {modes_running(node)} mode "
                "(switch with /supervisor/change_system_mode)"
            )

    def available(self, name: str) -> bool:
        return self.active if name == POSE else True

    # --- localization -----------------------------------------------------------------

    def _stop_estimators(self) -> None:
        self._map_odom = None
        try:
            self._engine().call("stop")
        except EngineError as e:
            log.warning("stopping the estimators: %s", e)

    def _start_localization(self, pose: Pose2 | None = None, cov: Any = None) -> str:
        assert self.loaded is not None and self.loaded_grid is not None
        if pose is None:
            pose = self._poses.get(self.loaded, (0.0, 0.0, 0.0))
            cov = START_COVARIANCE
        self._estimate_t, self._stalled = 0.0, False  # a fresh run: judged from its first
        self._engine().call("localize", self.loaded_grid, pose, cov)
        self.mapping = False
        self.localizing = True
        at = f"({pose[0]:.2f}, {pose[1]:.2f}, {math.degrees(pose[2]):.0f} deg)"
        return f"localizing on map {self.loaded!r} from {at}"

    def start_localization(self) -> str:
        with self._lock:
            self.require("localization_node")
            if self.localizing:
                return f"localization runs already, on map {self.loaded!r}"
            if self.loaded is None:
                raise NavError("no map is loaded: load one with /map_manager/load_map first")
            return self._start_localization()

    def stop_localization(self) -> str:
        with self._lock:
            self.require("localization_node")
            if not self.localizing:
                return "localization was not running"
            self._stop_estimators()
            self.localizing = False
            return "localization stopped"

    def reset_localization(self) -> str:
        with self._lock:
            self.require("localization_node")
            if self.loaded is None:
                raise NavError("no map is loaded: load one with /map_manager/load_map first")
            self._stop_estimators()
            self.localizing = False
            return "localization restarted: " + self._start_localization()

    def relocalize(self, pose: Pose, covariance: list[float]) -> str:
        with self._lock:
            self.require("localization_node")
            if not self.localizing:
                raise NavError("localization is not running: start it with start_localization")
            q = pose.orientation
            n = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
            p = (
                pose.position.x,
                pose.position.y,
                yaw_of_quaternion(q.x / n, q.y / n, q.z / n, q.w / n),
            )
            cov = covariance3(covariance) + MIN_COVARIANCE
            self._engine().call("relocalize", p, cov)
            self._map_odom = None  # until the filter's first estimate from the new guess
            od = self._odom
            if od is not None:
                self._map_odom = compose(p, inverse(od[1]))
            return f"relocalized at ({p[0]:.2f}, {p[1]:.2f}, {math.degrees(p[2]):.1f} deg)"
