"""A LeRobot dataset (LeRobotDataset v3.0) on disk, written without lerobot.

The layout follows ``lerobot.datasets`` (lerobot 0.6.2, commit 7427f31 of
huggingface/lerobot; docs/lerobot.md): ``meta/info.json`` (the features, the counts,
the path templates), ``meta/stats.json`` (the statistics over all frames),
``meta/tasks.parquet`` (the task strings, indexed by ``task``, with ``task_index``),
``meta/episodes/chunk-000/file-000.parquet`` (one row per episode: its task, length,
data and video files, its place in them, its statistics), the frames in
``data/chunk-CCC/file-FFF.parquet`` and each camera's video in
``videos/observation.images.NAME/chunk-CCC/file-FFF.mp4``.

Each episode gets its own data and video files (file index = episode index within a
chunk of 1000): the format allows several episodes per file, but one per file lets
every file be written once, to a temporary name and renamed, so a crash or a discarded
episode never leaves half a file where a reader looks. The metadata files are
rewritten, each atomically, after every episode, ``info.json`` last: a reader sees the
dataset as it was after the last whole episode. Opening a folder that holds a dataset
appends to it, once its fps and features are the ones asked for.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from gateway.supervisor import atomic_write

from . import stats as st
from .layout import Layout

if TYPE_CHECKING:
    from .episode import Episode

CODEBASE_VERSION: Final = "v3.0"
#: What ``robot_type`` says in info.json (and ``lerobot_robot_rgw``'s robot type).
ROBOT_TYPE: Final = "rgw"
CHUNKS_SIZE: Final = 1000
DATA_FILES_SIZE_IN_MB: Final = 100
VIDEO_FILES_SIZE_IN_MB: Final = 200
CHUNK_FILE: Final = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH: Final = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH: Final = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
EPISODES_PATH: Final = "meta/episodes/" + CHUNK_FILE + ".parquet"
INFO_PATH: Final = "meta/info.json"
STATS_PATH: Final = "meta/stats.json"
TASKS_PATH: Final = "meta/tasks.parquet"
#: Where an episode's files are while it is recorded (no reader globs it).
PARTS: Final = ".parts"
#: The features LeRobot adds to every dataset (lerobot.utils.constants.DEFAULT_FEATURES).
DEFAULT_FEATURES: Final[dict[str, dict[str, Any]]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
#: The robot's clock at each frame (s): the stamp of the state the frame holds.
ROBOT_TIME: Final = "observation.robot_time"
MAX_TASK: Final = 1000


class DatasetError(ValueError):
    """A dataset cannot be opened or written as asked (the message names the rule)."""


def check_task(task: str) -> str:
    if not task.strip() or len(task) > MAX_TASK or any(c in task for c in "\r\n\0"):
        raise DatasetError(
            f"task must be one line of 1-{MAX_TASK} characters, not blank, got {task[:40]!r}"
        )
    return task


def features(layout: Layout) -> dict[str, dict[str, Any]]:
    """The ``features`` of info.json for ``layout`` (video ``info`` comes later)."""
    names = list(layout.names)
    out: dict[str, dict[str, Any]] = {
        "observation.state": {"dtype": "float32", "shape": [len(names)], "names": names},
        "action": {"dtype": "float32", "shape": [len(names)], "names": list(names)},
        ROBOT_TIME: {"dtype": "float64", "shape": [1], "names": None},
    }
    for cam in layout.cameras:
        out[cam.key] = {
            "dtype": "video",
            "shape": [cam.height, cam.width, 3],
            "names": ["height", "width", "channels"],
        }
    out.update(json.loads(json.dumps(DEFAULT_FEATURES)))
    return out


def _arrow_type(ft: dict[str, Any]) -> pa.DataType:
    t = pa.from_numpy_dtype(np.dtype(ft["dtype"]))
    return t if ft["shape"] == [1] else pa.list_(t, ft["shape"][0])


def _hf_feature(ft: dict[str, Any]) -> dict[str, Any]:
    """A feature as ``datasets`` 4 describes it in a Parquet file's metadata."""
    value = {"dtype": ft["dtype"], "_type": "Value"}
    return (
        value
        if ft["shape"] == [1]
        else {"feature": value, "length": ft["shape"][0], "_type": "List"}
    )


def _write_parquet(path: Path, table: pa.Table) -> None:
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="snappy")
    atomic_write(path, buf.getvalue())


def _tasks_table(tasks: list[str]) -> pa.Table:
    """``meta/tasks.parquet`` as pandas writes LeRobot's DataFrame (the index ``task``)."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {"name": None, "field_name": None, "pandas_type": "unicode",
             "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}
        ],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }  # fmt: skip
    schema = pa.schema(
        [("task_index", pa.int64()), ("task", pa.string())],
        metadata={b"pandas": json.dumps(pandas_meta).encode()},
    )
    return pa.table([list(range(len(tasks))), tasks], schema=schema)


def _stats_json(stats: dict[str, st.Stats]) -> dict[str, dict[str, Any]]:
    return {
        key: {k: (v.astype(np.int64) if k == "count" else v).tolist() for k, v in s.items()}
        for key, s in stats.items()
    }


class Dataset:
    """The dataset in ``root``: created if the folder holds none, appended to if it
    holds one recorded with the same ``fps`` and ``layout``."""

    def __init__(
        self, root: Path, *, layout: Layout, fps: int, robot_type: str = ROBOT_TYPE
    ) -> None:
        if not (1 <= fps <= 1000):
            raise DatasetError(f"fps must be 1-1000 frames per second, got {fps}")
        self.root, self.layout, self.fps, self.robot_type = Path(root), layout, fps, robot_type
        self.features = features(layout)
        self.tasks: list[str] = []
        self.episodes: list[dict[str, Any]] = []
        self._stats: list[dict[str, st.Stats]] = []
        self._recording: Episode | None = None
        info_path = self.root / INFO_PATH
        if info_path.exists():
            self._load(info_path)
        elif self.root.exists() and any(p.name != PARTS for p in self.root.iterdir()):
            raise DatasetError(f"{self.root} holds files but no {INFO_PATH}: not a dataset")
        else:
            self._write_meta()

    def _load(self, info_path: Path) -> None:
        try:
            info = json.loads(info_path.read_text())
        except (OSError, ValueError) as e:
            raise DatasetError(f"{info_path}: cannot read it ({e})") from e
        if info.get("codebase_version") != CODEBASE_VERSION:
            raise DatasetError(
                f"{info_path}: codebase_version is {info.get('codebase_version')!r}, "
                f"this writer appends to {CODEBASE_VERSION} only"
            )
        if info.get("fps") != self.fps:
            raise DatasetError(f"{self.root} was recorded at fps {info.get('fps')}, not {self.fps}")
        theirs = {
            k: {f: v.get(f) for f in ("dtype", "shape", "names")}
            for k, v in info.get("features", {}).items()
        }
        ours = {
            k: {f: v.get(f) for f in ("dtype", "shape", "names")} for k, v in self.features.items()
        }
        if theirs != ours:
            raise DatasetError(
                f"{self.root} has the features {sorted(theirs)} (or other names or shapes); "
                f"this recording has {sorted(ours)}"
            )
        self.features = info["features"]
        if info.get("total_episodes", 0) > 0:
            self.tasks = pq.read_table(self.root / TASKS_PATH).column("task").to_pylist()
            rows = pq.read_table(self.root / EPISODES_PATH.format(chunk_index=0, file_index=0))
            for row in rows.to_pylist():
                stats = {
                    k: {
                        s: np.asarray(row.pop(f"stats/{k}/{s}"), dtype=np.float64)
                        for s in ("min", "max", "mean", "std", "count", *st.QUANTILE_KEYS)
                    }
                    for k in self.features
                }
                self._stats.append(stats)
                self.episodes.append(row)

    @property
    def total_frames(self) -> int:
        return int(self.episodes[-1]["dataset_to_index"]) if self.episodes else 0

    @property
    def video_keys(self) -> list[str]:
        return [c.key for c in self.layout.cameras]

    def episode(self, task: str) -> Episode:
        """Begin recording the next episode (one at a time)."""
        from .episode import Episode

        if self._recording is not None and not self._recording.done:
            raise DatasetError("an episode is being recorded: save or discard it first")
        self._recording = Episode(self, len(self.episodes), check_task(task))
        return self._recording

    def parts(self) -> Path:
        return self.root / PARTS

    @staticmethod
    def place(index: int) -> tuple[int, int]:
        """(chunk, file) of episode ``index``'s data and video files."""
        return index // CHUNKS_SIZE, index % CHUNKS_SIZE

    def task_index(self, task: str) -> int:
        if task not in self.tasks:
            self.tasks.append(task)
        return self.tasks.index(task)

    def data_table(self, columns: dict[str, Any]) -> pa.Table:
        """The frames of an episode, as the data files hold them."""
        keys = [k for k, ft in self.features.items() if ft["dtype"] != "video"]
        hf = {"info": {"features": {k: _hf_feature(self.features[k]) for k in keys}}}
        schema = pa.schema(
            [(k, _arrow_type(self.features[k])) for k in keys],
            metadata={b"huggingface": json.dumps(hf).encode()},
        )
        arrays = []
        for k in keys:
            t = _arrow_type(self.features[k])
            a = np.asarray(columns[k])
            if pa.types.is_fixed_size_list(t):
                flat = pa.array(a.reshape(-1), type=t.value_type)
                arrays.append(pa.FixedSizeListArray.from_arrays(flat, t.list_size))
            else:
                arrays.append(pa.array(a, type=t))
        return pa.Table.from_arrays(arrays, schema=schema)

    def commit(
        self,
        index: int,
        task: str,
        data: pa.Table,
        stats: dict[str, st.Stats],
        videos: dict[str, float],
    ) -> None:
        """Put episode ``index``'s files in place and rewrite the metadata: called by
        :meth:`Episode.save` once the videos are in place."""
        chunk, file = self.place(index)
        _write_parquet(self.root / DATA_PATH.format(chunk_index=chunk, file_index=file), data)
        start = self.total_frames
        row: dict[str, Any] = {
            "episode_index": index,
            "tasks": [task],
            "length": data.num_rows,
            "data/chunk_index": chunk,
            "data/file_index": file,
            "dataset_from_index": start,
            "dataset_to_index": start + data.num_rows,
        }
        for key, duration in videos.items():
            row[f"videos/{key}/chunk_index"] = chunk
            row[f"videos/{key}/file_index"] = file
            row[f"videos/{key}/from_timestamp"] = 0.0
            row[f"videos/{key}/to_timestamp"] = duration
        self.episodes.append(row)
        self._stats.append(stats)
        if len(self.episodes) == 1:
            self._probe_videos()
        self._write_meta()

    def _probe_videos(self) -> None:
        """Each video feature's ``info`` from its first file, as lerobot's
        ``get_video_info`` reads it."""
        for key in self.video_keys:
            path = self.root / VIDEO_PATH.format(video_key=key, chunk_index=0, file_index=0)
            with av.open(str(path)) as f:
                s = f.streams.video[0]
                self.features[key]["info"] = {
                    "video.height": s.height,
                    "video.width": s.width,
                    "video.codec": s.codec_context.codec.canonical_name,
                    "video.pix_fmt": s.pix_fmt,
                    "video.fps": int(s.base_rate or self.fps),
                    "video.channels": 3,
                    "has_audio": False,
                    "is_depth_map": False,
                }

    def _write_meta(self) -> None:
        n = len(self.episodes)
        if n:
            _write_parquet(self.root / TASKS_PATH, _tasks_table(self.tasks))
            rows = []
            for row, stats in zip(self.episodes, self._stats, strict=True):
                r = dict(row)
                for key, s in stats.items():
                    for k, v in s.items():
                        r[f"stats/{key}/{k}"] = (v.astype(np.int64) if k == "count" else v).tolist()
                r["meta/episodes/chunk_index"] = 0
                r["meta/episodes/file_index"] = 0
                rows.append(r)
            _write_parquet(
                self.root / EPISODES_PATH.format(chunk_index=0, file_index=0),
                pa.Table.from_pylist(rows),
            )
            total = {k: st.aggregate([s[k] for s in self._stats]) for k in self._stats[0]}
            atomic_write(self.root / STATS_PATH, json.dumps(_stats_json(total), indent=4).encode())
        info = {
            "codebase_version": CODEBASE_VERSION,
            "fps": self.fps,
            "features": self.features,
            "total_episodes": n,
            "total_frames": self.total_frames,
            "total_tasks": len(self.tasks),
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
            "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if self.video_keys else None,
            "robot_type": self.robot_type,
            "splits": {"train": f"0:{n}"} if n else {},
        }
        atomic_write(self.root / INFO_PATH, json.dumps(info, indent=4).encode())

    def close(self) -> None:
        """Discard an episode still being recorded and remove the parts folder."""
        if self._recording is not None and not self._recording.done:
            self._recording.discard()
        shutil.rmtree(self.parts(), ignore_errors=True)
