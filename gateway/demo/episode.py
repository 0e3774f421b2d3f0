"""One episode being recorded: its frames, and each camera's video as it is encoded.

A frame is the state, the action that was sent at that moment, the robot's clock
(``observation.robot_time``, s) and one image per camera of the layout. ``timestamp``
is ``frame_index / fps``: the recorder takes a frame each time the robot's clock passes
the next ``1 / fps`` instant after the episode began, which is what LeRobot checks
(``timestamp`` steps of ``1 / fps`` within 1e-4 s) and how it finds a row's video frame.
The videos are encoded while the episode runs (nothing piles up in memory); a saved
episode's files are renamed into place, a discarded one's are deleted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt

from . import stats as st
from .video import VideoWriter

if TYPE_CHECKING:
    from .dataset import Dataset

#: Image statistics sample at most about this many frames (every k-th, k doubling).
IMAGE_SAMPLES: Final = 100


class Episode:
    """Frames of episode ``index`` of ``dataset`` with task ``task``; :meth:`save` or
    :meth:`discard` ends it."""

    def __init__(self, dataset: Dataset, index: int, task: str) -> None:
        self.dataset, self.index, self.task = dataset, index, task
        self.done = False
        self.states: list[npt.NDArray[np.float32]] = []
        self.actions: list[npt.NDArray[np.float32]] = []
        self.robot_times: list[float] = []
        self._samples: dict[str, list[npt.NDArray[np.uint8]]] = {}
        self._stride = 1
        self.videos: dict[str, VideoWriter] = {}
        parts = dataset.parts()
        for cam in dataset.layout.cameras:
            self.videos[cam.key] = VideoWriter(
                parts / f"{cam.key}-{index:06d}.mp4",
                width=cam.width, height=cam.height, fps=dataset.fps,
            )  # fmt: skip
            self._samples[cam.key] = []

    @property
    def frames(self) -> int:
        return len(self.states)

    def add(
        self,
        state: Sequence[float] | npt.NDArray[np.floating],
        action: Sequence[float] | npt.NDArray[np.floating],
        robot_time: float,
        images: Mapping[str, npt.NDArray[np.uint8]] | None = None,
    ) -> None:
        """Append a frame. ``images`` maps each camera's name to its RGB frame."""
        if self.done:
            raise ValueError(f"episode {self.index} is over: it was saved or discarded")
        n = self.dataset.layout.size
        s = np.asarray(state, dtype=np.float32)
        a = np.asarray(action, dtype=np.float32)
        for what, v in (("state", s), ("action", a)):
            if v.shape != (n,):
                raise ValueError(f"{what} must have {n} entries (the layout's), got {v.shape}")
            if not np.isfinite(v).all():
                raise ValueError(f"{what} must be finite, got {v.tolist()}")
        if not math.isfinite(robot_time) or (
            self.robot_times and robot_time < self.robot_times[-1]
        ):
            raise ValueError(f"robot_time must be finite and not go back, got {robot_time}")
        images = images or {}
        names = {c.key: c.name for c in self.dataset.layout.cameras}
        missing = [name for name in names.values() if name not in images]
        if missing:
            raise ValueError(f"the frame lacks the cameras {', '.join(missing)}")
        for key, name in names.items():
            self.videos[key].add(images[name])
        if self.frames % self._stride == 0:
            for key, name in names.items():
                self._samples[key].append(st.downsample(images[name]).copy())
            if len(next(iter(self._samples.values()), [])) >= 2 * IMAGE_SAMPLES:
                self._stride *= 2
                for key in self._samples:
                    self._samples[key] = self._samples[key][::2]
        self.states.append(s)
        self.actions.append(a)
        self.robot_times.append(float(robot_time))

    def save(self) -> int:
        """Write the episode into the dataset; returns its index. An episode with no
        frames cannot be saved (discard it)."""
        if self.done:
            raise ValueError(f"episode {self.index} is over: it was saved or discarded")
        if not self.frames:
            raise ValueError(f"episode {self.index} has no frames: nothing to save")
        ds = self.dataset
        self.done = True
        try:
            n = self.frames
            start = ds.total_frames
            columns: dict[str, npt.NDArray[np.generic]] = {
                "observation.state": np.stack(self.states),
                "action": np.stack(self.actions),
                "observation.robot_time": np.asarray(self.robot_times, dtype=np.float64),
                "timestamp": (np.arange(n) / ds.fps).astype(np.float32),
                "frame_index": np.arange(n, dtype=np.int64),
                "episode_index": np.full(n, self.index, dtype=np.int64),
                "index": np.arange(start, start + n, dtype=np.int64),
                "task_index": np.full(n, ds.task_index(self.task), dtype=np.int64),
            }
            stats = {k: st.feature_stats(v) for k, v in columns.items()}
            chunk, file = ds.place(self.index)
            from .dataset import VIDEO_PATH

            durations = {}
            for key, video in self.videos.items():
                stats[key] = st.image_stats(self._samples[key])
                video.commit(
                    ds.root / VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file)
                )
                durations[key] = n / ds.fps
            ds.commit(self.index, self.task, ds.data_table(columns), stats, durations)
        except BaseException:
            for video in self.videos.values():
                video.discard()
            raise
        return self.index

    def discard(self) -> None:
        """Drop the episode: nothing of it stays on disk."""
        if self.done:
            return
        self.done = True
        for video in self.videos.values():
            video.discard()
