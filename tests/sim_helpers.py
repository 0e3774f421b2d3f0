"""Helpers for tests against the simulated robot: a gateway on SimBackend, waits in
simulated time, recordings of what the physics did."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from backends.sim import SimBackend
from gateway.client import Robot, connect
from gateway.robot import HOME
from gateway.server import Gateway
from schemas import JOINT_NAMES

HOME_Q = np.array([HOME[n] for n in JOINT_NAMES])


def sim_wait(backend: SimBackend, seconds: float, timeout: float = 60.0) -> None:
    """Wait until ``seconds`` of simulated time have passed."""
    t_end = backend.robot.time + seconds
    deadline = time.monotonic() + timeout
    while backend.robot.time < t_end:
        if time.monotonic() > deadline:
            raise TimeoutError(f"the simulation did not advance {seconds} s")
        time.sleep(0.002)


def sim_until(
    backend: SimBackend, pred: Callable[[], bool], seconds: float = 10.0, timeout: float = 60.0
) -> bool:
    """Poll ``pred`` until true or ``seconds`` of simulated time have passed."""
    t_end = backend.robot.time + seconds
    deadline = time.monotonic() + timeout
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
