"""The robot over Zenoh, as LeRobot's ``Robot`` sees one.

Features are named as robot-gateway's datasets name them (``gateway.demo.layout``: the
20 joints, the grippers or hands, the base velocity, one float each; each camera as
(H, W, 3)), so ``lerobot-replay`` of a dataset that ``rgw demo`` wrote sends its
``action`` names straight back. ``send_action`` goes through the same actuator as
``rgw act run``: one WholeBody joint stream (the controller's limits and the stream's
watchdog apply), the grippers or hands, the base; only in ACT mode; and the connection
holds a dead-man token, so the robot holds if this process dies.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from lerobot.robots.robot import Robot

from gateway.client import connect
from gateway.demo.actuator import Actuator
from gateway.demo.layout import Layout
from gateway.demo.observer import Observer
from gateway.demo.rollout import require_act_mode

from .config_rgw import RgwConfig


class Rgw(Robot):
    config_class = RgwConfig
    name = "rgw"

    def __init__(self, config: RgwConfig) -> None:
        super().__init__(config)
        self.config = config
        self._robot: Any = None
        self._observer: Observer | None = None
        self._actuator: Actuator | None = None
        self._layout: Layout = Layout(config.end_effector)

    @property
    def observation_features(self) -> dict[str, Any]:
        feats: dict[str, Any] = {n: float for n in self._layout.names}
        for cam in self._layout.cameras:
            feats[cam.name] = (cam.height, cam.width, 3)
        return feats

    @property
    def action_features(self) -> dict[str, Any]:
        return {n: float for n in self._layout.names}

    @property
    def is_connected(self) -> bool:
        return self._robot is not None

    def connect(self, calibrate: bool = True) -> None:
        self._robot = connect(
            self.config.locator, namespace=self.config.namespace, stop_on_loss=True
        )
        self._observer = Observer(self._robot, self.config.end_effector, self.config.cameras_names)
        self._layout = self._observer.layout()

    @property
    def is_calibrated(self) -> bool:
        return True  # the robot's encoders are absolute: nothing to calibrate

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def get_observation(self) -> dict[str, Any]:
        assert self._observer is not None, "connect() first"
        state = self._observer.state()
        obs: dict[str, Any] = {n: float(v) for n, v in zip(self._layout.names, state, strict=True)}
        if self._layout.cameras:
            obs.update(self._observer.images())
        return obs

    def send_action(self, action: dict[str, Any]) -> dict[str, Any]:
        assert self._robot is not None, "connect() first"
        if self._actuator is None:
            if self.config.require_act_mode:
                require_act_mode(self._robot)
            self._actuator = Actuator(self._robot, self._layout).open()
        why = self._actuator.ended()
        if why:
            raise RuntimeError(f"rgw: {why}; the robot holds")
        state = self._observer.state() if self._observer is not None else None
        a = np.array(
            [float(action.get(n, state[i] if state is not None else 0.0))
             for i, n in enumerate(self._layout.names)]
        )  # fmt: skip
        self._actuator.send(a)
        return {n: float(v) for n, v in zip(self._layout.names, a, strict=True)}

    def disconnect(self) -> None:
        if self._actuator is not None:
            self._actuator.close()
            self._actuator = None
        if self._observer is not None:
            self._observer.close()
            self._observer = None
        if self._robot is not None:
            self._robot.close()
            self._robot = None
