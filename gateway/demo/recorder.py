"""Episodes of a robot that someone drives (teleop, a script, another policy), recorded
into a LeRobot dataset: what ``rgw demo record`` runs, and the SDK's way to do it.

>>> with connect("tcp/127.0.0.1:7447") as robot:                  # doctest: +SKIP
...     rec = DemoRecorder(robot, Path("demos"), fps=30, cameras=["left_eye"])
...     rec.start("pick up the box")   # frames from now on
...     ...                            # drive the robot
...     rec.stop()                     # the episode is saved (or rec.discard())
...     rec.close()

While an episode runs, a thread takes a frame each ``1 / fps`` of the robot's clock
(:class:`~gateway.demo.observer.Observer`): the state, the commanded targets seen on
the command topics (:class:`~gateway.demo.commands.Commands`) as the action, the
cameras. It sends nothing: the robot is driven by whoever drives it.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gateway.client import Robot
from schemas import message_type

from .commands import TOPICS, Commands
from .dataset import Dataset
from .episode import Episode
from .observer import Observer, stamp_of


class RecorderError(RuntimeError):
    """A start, stop or discard out of turn (the message says which)."""


class DemoRecorder:
    """Records episodes of ``robot`` into the dataset at ``root``."""

    def __init__(
        self,
        robot: Robot,
        root: Path,
        *,
        fps: int = 30,
        end_effector: str = "grippers",
        cameras: Sequence[str] = (),
        task: str = "",
        timeout: float = 30.0,
    ) -> None:
        self.robot, self.fps, self.task, self.timeout = robot, fps, task, timeout
        self.observer = Observer(robot, end_effector, cameras)
        self.layout = self.observer.layout(timeout)
        self.dataset = Dataset(Path(root), layout=self.layout, fps=fps)
        self.commands = Commands(self.layout)
        self._lock = threading.Lock()
        self._subs: list[Any] = []
        for name in TOPICS:
            if robot.available(name):
                served, e = robot.resolve(name)
                self._subs.append(
                    robot.node.subscribe(served, message_type(e), self._command(name))
                )
        self._episode: Episode | None = None
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def _command(self, name: str) -> Any:
        def on(msg: Any) -> None:  # on Zenoh's thread: never waits
            js = self.observer.joints.latest()
            t = stamp_of(js) if js is not None else 0.0
            with self._lock:
                self.commands.on(name, msg, t, self.observer.state(js))

        return on

    @property
    def recording(self) -> bool:
        return self._episode is not None

    @property
    def frames(self) -> int:
        ep = self._episode
        return ep.frames if ep is not None else 0

    def start(self, task: str | None = None) -> int:
        """Begin an episode (``task``, or the recorder's); returns its index."""
        if self._episode is not None:
            raise RecorderError("an episode is being recorded: stop or discard it first")
        self._episode = self.dataset.episode(task or self.task)
        self._running.set()
        self.error = None
        self._thread = threading.Thread(target=self._loop, name="demo-recorder", daemon=True)
        self._thread.start()
        return self._episode.index

    def _loop(self) -> None:
        ep = self._episode
        assert ep is not None
        try:
            t0 = self.observer.now(self.timeout)
            k = 0
            while self._running.is_set():
                js = self.observer.tick(t0 + k / self.fps, self.timeout)
                with self._lock:
                    state = self.observer.state(js)
                    action = self.commands.action(state, stamp_of(js))
                images = self.observer.images() if self.layout.cameras else {}
                if not self._running.is_set():
                    break
                ep.add(state, np.asarray(action), stamp_of(js), images)
                k += 1
        except BaseException as e:  # a lost gateway: stop() says it
            self.error = e

    def _end(self) -> Episode:
        ep = self._episode
        if ep is None:
            raise RecorderError("no episode is being recorded: start one first")
        self._running.clear()
        if self._thread is not None:
            self._thread.join(self.timeout)
        self._episode = None
        return ep

    def stop(self) -> int:
        """End the episode and save it; returns its index."""
        ep = self._end()
        if self.error is not None:
            ep.discard()
            raise RecorderError(f"the episode was lost: {self.error}") from self.error
        return ep.save()

    def discard(self) -> None:
        """End the episode and keep nothing of it."""
        self._end().discard()

    def close(self) -> None:
        if self._episode is not None:
            self.discard()
        for s in self._subs:
            s.undeclare()
        self.observer.close()
        self.dataset.close()
