"""Demonstrations: episodes of the robot as LeRobot datasets (LeRobotDataset v3.0).

``layout`` names what a frame holds (``observation.state``, ``action``, the cameras),
``video`` encodes a camera's frames to MP4 with PyAV, ``stats`` computes the per-feature
statistics the format keeps, ``dataset`` writes the dataset (Parquet with pyarrow,
``meta/info.json``, ``meta/stats.json``, ``meta/tasks.parquet``, ``meta/episodes/``) and
``episode`` is one episode being recorded. lerobot itself is not needed to write one;
see docs/lerobot.md.
"""

from .dataset import CODEBASE_VERSION, Dataset, DatasetError
from .episode import Episode
from .layout import Layout
from .video import VideoWriter, video_codec

__all__ = [
    "CODEBASE_VERSION",
    "Dataset",
    "DatasetError",
    "Episode",
    "Layout",
    "VideoWriter",
    "video_codec",
]
