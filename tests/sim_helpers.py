"""Helpers for tests against the simulated robot: a gateway on SimBackend, waits in
simulated time, recordings of what the physics did."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from backends.navstack.se2 import yaw_of_quaternion
from backends.sim import SimBackend
from gateway.client import Robot, connect
from gateway.robot import HOME
from gateway.server import Gateway
from schemas import JOINT_NAMES, Event, NavigationStatus, Path, PoseStamped

HOME_Q = np.array([HOME[n] for n in JOINT_NAMES])


def _wall_bound(seconds: float, timeout: float | None) -> float:
    # for a simulation that stopped, not for a slow one: a starved 2-core machine runs
    # it at a tenth of real time or less
    return time.monotonic() + (timeout if timeout is not None else 60.0 + 20.0 * seconds)


def sim_wait(backend: SimBackend, seconds: float, timeout: float | None = None) -> None:
    """Wait until ``seconds`` of simulated time have passed."""
    t_end = backend.robot.time + seconds
    deadline = _wall_bound(seconds, timeout)
    while backend.robot.time < t_end:
        if time.monotonic() > deadline:
            raise TimeoutError(f"the simulation did not advance {seconds} s")
        time.sleep(0.002)


def sim_until(
    backend: SimBackend,
    pred: Callable[[], bool],
    seconds: float = 10.0,
    timeout: float | None = None,
) -> bool:
    """Poll ``pred`` until true or ``seconds`` of simulated time have passed."""
    t_end = backend.robot.time + seconds
    deadline = _wall_bound(seconds, timeout)
    while True:
        if pred():
            return True
        if backend.robot.time > t_end or time.monotonic() > deadline:
            return False
        time.sleep(0.002)


class Recorder:
    """Samples, each cycle in the loop, whatever ``fn(robot)`` returns."""

    def __init__(self, backend: SimBackend, fn: Callable[[Any], Any]) -> None:
        self.samples: list[Any] = []
        self.on = False
        self._fn = fn
        backend.on_cycle(self._hook)

    def _hook(self, robot: Any) -> None:
        if self.on:
            self.samples.append(self._fn(robot))


@contextmanager
def recording(backend: SimBackend, fn: Callable[[Any], Any]) -> Iterator[Recorder]:
    rec = Recorder(backend, fn)
    rec.on = True
    try:
        yield rec
    finally:
        rec.on = False
        backend._hooks.remove(rec._hook)


def move(
    robot: Robot, type_: str, group: str, target: list[float] | None = None, timeout: float = 120.0
) -> Any:
    return robot.action(
        "/control/move_robot",
        {"type": type_, "motion_group": group, "target": target or []},
        timeout=timeout,
    ).result


def prop(robot: Robot, name: str, value: str = "") -> Any:
    return robot.call("/control/set_property", {"property_type": name, "value": value})


def sim_gateway(state_dir: Any, **backend: Any) -> Iterator[tuple[SimBackend, Robot]]:
    """A gateway on a SimBackend on a free loopback port, and a client of it (without the
    navigation stack unless ``navigation=True``: it costs a process and a core's share)."""
    from pathlib import Path

    from .conftest import free_port, locator

    port = free_port()
    backend.setdefault("navigation", False)
    b = SimBackend(**backend)
    gw = Gateway(b, listen=[locator(port)], state_dir=Path(state_dir))
    try:
        with connect(locator(port), timeout=20) as robot:
            yield b, robot
    finally:
        gw.close()


class NavWatch:
    """Everything the robot says about base goals, received over Zenoh: the statuses on
    ``_gateway/navigation``, the paths on ``_gateway/navigation/path``, the records on
    ``_gateway/events``, and the simulator's ground truth as (t, x, y, yaw)."""

    def __init__(self, robot: Robot) -> None:
        self.status: list[NavigationStatus] = []
        self.events: list[Event] = []
        self.paths: list[Path] = []
        self.truth: list[tuple[float, float, float, float]] = []
        self.lock = threading.Lock()
        n = robot.node
        self.subs = [
            n.subscribe("_gateway/navigation", NavigationStatus, self._add(self.status)),
            n.subscribe("_gateway/events", Event, self._add(self.events)),
            n.subscribe("_gateway/navigation/path", Path, self._add(self.paths)),
            n.subscribe("/_sim/ground_truth", PoseStamped, self._on_truth),
        ]

    def _add(self, into: list[Any]) -> Any:
        def add(m: Any) -> None:
            with self.lock:
                into.append(m)

        return add

    def _on_truth(self, m: PoseStamped) -> None:
        q, p, t = m.pose.orientation, m.pose.position, m.header.stamp
        with self.lock:
            self.truth.append(
                (t.sec + 1e-9 * t.nanosec, p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w))
            )

    def of(self, goal_id: int) -> list[NavigationStatus]:
        with self.lock:
            return [s for s in self.status if s.goal_id == goal_id]

    def by_stamp(self, sec: int) -> list[NavigationStatus]:
        with self.lock:
            return [s for s in self.status if s.goal_stamp.sec == sec]

    def last_state(self, sec: int) -> str:
        s = self.by_stamp(sec)
        return s[-1].state if s else ""

    def pose(self) -> tuple[float, float, float]:
        with self.lock:
            return self.truth[-1][1:]

    def event(self, where: str, code: str, timeout: float = 10.0) -> Event:
        """The latest ``code`` record whose source contains ``where``, waited for."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                hit = [e for e in self.events if where in e.source and e.code == code]
            if hit:
                return hit[-1]
            time.sleep(0.01)
        raise AssertionError(f"no {code} event on {where}: {[e.code for e in self.events]}")

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
