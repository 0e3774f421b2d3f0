"""A recording of ``rgw record`` (MCAP, docs/recording.md) as one episode of a LeRobot
dataset: ``rgw demo from-mcap FILE OUT``.

The recording's clock is its messages' ``log_time`` (the gateway's clock: simulated
time for ``rgw sim``). A frame is taken each time the joint feedback passes the next
``1 / fps`` instant after the first joint message; it holds the newest message of each
other feed by then (grippers or hands, odometry, the cameras if they were recorded:
``rgw record '/camera/*' ...``) and, as the action, the commanded targets of the
recorded command topics (:class:`~gateway.demo.commands.Commands`). Channels are
matched by their ``plain_name`` (the recorder notes it), so a recording of the
simulator's twins (``/feedback/joint_sim``) reads as the robot's own names.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from gateway.record.mcapfile import Scan, scan
from schemas.joints import JOINT_NAMES

from .commands import TOPICS, Commands
from .dataset import Dataset
from .layout import Camera, Layout
from .observer import CAMERA_TOPICS, JOINTS


class ConvertError(ValueError):
    """The recording cannot become an episode (the message says why)."""


def _rgb(msg: dict[str, Any]) -> npt.NDArray[np.uint8]:
    if msg.get("encoding") != "rgb8":
        raise ConvertError(f"a camera for a dataset must be rgb8, got {msg.get('encoding')}")
    data = base64.b64decode(msg["data"]) if isinstance(msg["data"], str) else bytes(msg["data"])
    h, w, step = int(msg["height"]), int(msg["width"]), int(msg["step"])
    return np.frombuffer(data, np.uint8).reshape(h, step)[:, : w * 3].reshape(h, w, 3)


def convert(
    path: Path,
    root: Path,
    *,
    task: str,
    fps: int = 30,
    end_effector: str = "grippers",
    cameras: Sequence[str] = (),
) -> tuple[int, int]:
    """Append the recording at ``path`` to the dataset at ``root`` as one episode;
    returns (episode index, frames)."""
    unknown = [c for c in cameras if c not in CAMERA_TOPICS]
    if unknown:
        raise ConvertError(
            f"unknown camera {', '.join(unknown)}; cameras are {', '.join(CAMERA_TOPICS)}"
        )
    camera_of = {CAMERA_TOPICS[c]: c for c in cameras}
    kind = "gripper" if end_effector == "grippers" else "hand"
    tools = {f"/feedback/{kind}/left": 0, f"/feedback/{kind}/right": 1}
    wanted = {JOINTS, "/feedback/odom", *tools, *TOPICS, *camera_of}
    state_scan = Scan()
    latest: dict[str, Any] = {}
    images: dict[str, npt.NDArray[np.uint8]] = {}
    layout: Layout | None = None
    commands: Commands | None = None
    dataset: Dataset | None = None
    episode = None
    t0: float | None = None
    k = 0
    pending: list[tuple[str, dict[str, Any], float]] = []

    def state() -> npt.NDArray[np.float64]:
        js = latest.get(JOINTS)
        by_name = dict(zip(js["name"], js["position"], strict=False)) if js else {}
        q = [float(by_name.get(n, 0.0)) for n in JOINT_NAMES]
        per = 1 if end_effector == "grippers" else 6
        vals: list[float] = []
        for topic in tools:
            m = latest.get(topic)
            vals.extend([float(v) for v in m["position"][:per]] if m else [0.0] * per)
        o = latest.get("/feedback/odom")
        tw = o["twist"]["twist"] if o else None
        base = [tw["linear"]["x"], tw["linear"]["y"], tw["angular"]["z"]] if tw else [0.0] * 3
        return np.asarray([*q, *vals, *base], dtype=float)

    try:
        for channel, message in scan(path, state_scan):
            plain = channel.metadata.get("plain_name") or channel.topic
            if plain not in wanted:
                continue
            msg = json.loads(message.data)
            t = message.log_time * 1e-9
            if plain in camera_of:
                images[camera_of[plain]] = _rgb(msg)
                continue
            if plain in TOPICS:
                if commands is None:
                    pending.append((plain, msg, t))
                else:
                    commands.on(plain, msg, t, state())
                continue
            latest[plain] = msg
            if plain != JOINTS:
                continue
            if layout is None:
                if len(images) < len(camera_of):
                    continue  # a frame needs every camera: wait for their first pictures
                cams = tuple(
                    Camera(c, images[c].shape[1] // 2 * 2, images[c].shape[0] // 2 * 2)
                    for c in cameras
                )
                layout = Layout(end_effector, cams)
                commands = Commands(layout)
                for p, m, tp in pending:
                    commands.on(p, m, tp, state())
                dataset = Dataset(root, layout=layout, fps=fps)
                episode = dataset.episode(task)
                t0 = t
            assert commands is not None and episode is not None and t0 is not None
            if t + 1e-9 < t0 + k / fps:
                continue
            s = state()
            frame = {c.name: images[c.name][: c.height, : c.width] for c in layout.cameras}
            episode.add(s, commands.action(s, t), t, frame)
            k += 1
        if not state_scan.complete:
            raise ConvertError(f"{path}: {state_scan.problem}")
        if episode is None or episode.frames == 0:
            raise ConvertError(
                f"{path} holds no {JOINTS} messages"
                + (f" after every camera's first picture ({', '.join(cameras)})" if cameras else "")
                + ": record it with rgw record (and the cameras by name)"
            )
        return episode.save(), k
    except BaseException:
        if episode is not None and not episode.done:
            episode.discard()
        raise
    finally:
        if dataset is not None:
            dataset.close()
