"""The LeRobot dataset writer (gateway.demo) against the LeRobotDataset v3.0 format,
checked with pyarrow and PyAV only: the rules are lerobot 0.6.2's (``lerobot.datasets``:
the path templates, DEFAULT_FEATURES, the episodes' columns, how a row finds its video
frame), written out here rather than taken from the writer."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from gateway.demo import Dataset, DatasetError, Layout
from gateway.demo.layout import Camera, LayoutError
from schemas.joints import JOINT_NAMES

FPS = 30
W, H = 64, 48
CAMS = (Camera("left_eye", W, H), Camera("camera_r", W, H))
LENGTHS = [6, 9, 7, 12, 5, 8, 10, 6, 11, 7]  # 10 episodes
TASKS = ["pick up the box", "place the box"]
STAT_KEYS = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}


def level(episode: int, frame: int, cam: int) -> int:
    """Each frame a flat grey of its own: the video check finds the frame by it."""
    return (40 + 17 * frame + 29 * episode + 60 * cam) % 200 + 20


def make(root: Path, episodes: list[int] = LENGTHS, first: int = 0) -> Dataset:
    ds = Dataset(root, layout=Layout("grippers", CAMS), fps=FPS)
    n = ds.layout.size
    for e, length in enumerate(episodes, start=first):
        ep = ds.episode(TASKS[e % 2])
        for k in range(length):
            state = np.full(n, 0.01 * k + e, dtype=np.float32)
            images = {
                c.name: np.full((H, W, 3), level(e, k, i), np.uint8) for i, c in enumerate(CAMS)
            }
            ep.add(state, state + 0.5, robot_time=100.0 + e + k / FPS + 0.001, images=images)
        assert ep.save() == e
    return ds


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("ds") / "grasp"
    make(root)
    return root


def info_of(root: Path) -> dict:  # type: ignore[type-arg]
    return json.loads((root / "meta/info.json").read_text())


def test_info_json(dataset: Path) -> None:
    info = info_of(dataset)
    assert info["codebase_version"] == "v3.0"
    assert info["fps"] == FPS and info["robot_type"] == "rgw"
    assert info["total_episodes"] == 10 and info["total_frames"] == sum(LENGTHS)
    assert info["total_tasks"] == 2 and info["splits"] == {"train": "0:10"}
    assert info["chunks_size"] == 1000
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert (
        info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    )
    f = info["features"]
    ints = ("frame_index", "episode_index", "index", "task_index")
    for key, dtype in [("timestamp", "float32"), *((k, "int64") for k in ints)]:
        assert f[key] == {"dtype": dtype, "shape": [1], "names": None}
    names = f["observation.state"]["names"]
    assert names[:20] == list(JOINT_NAMES) and "RIGHT_GRIPPER" in names and "BASE_WZ" in names
    assert f["observation.state"] == {"dtype": "float32", "shape": [len(names)], "names": names}
    assert f["action"]["shape"] == [len(names)] and f["action"]["names"] == names
    for cam in ("left_eye", "camera_r"):
        v = f[f"observation.images.{cam}"]
        assert v["dtype"] == "video" and v["shape"] == [H, W, 3]
        assert v["names"] == ["height", "width", "channels"]
        assert v["info"]["video.height"] == H and v["info"]["video.width"] == W
        assert v["info"]["video.fps"] == FPS and v["info"]["video.pix_fmt"] == "yuv420p"
        assert v["info"]["video.channels"] == 3 and v["info"]["has_audio"] is False


def test_parquet_schema_and_frames(dataset: Path) -> None:
    info = info_of(dataset)
    n = info["features"]["observation.state"]["shape"][0]
    paths = sorted((dataset / "data").glob("*/*.parquet"))  # what lerobot's loader globs
    assert len(paths) == 10
    tables = [pq.read_table(p) for p in paths]
    expected = {
        "observation.state": pa.list_(pa.float32(), n),
        "action": pa.list_(pa.float32(), n),
        "observation.robot_time": pa.float64(),
        "timestamp": pa.float32(),
        "frame_index": pa.int64(),
        "episode_index": pa.int64(),
        "index": pa.int64(),
        "task_index": pa.int64(),
    }
    for t in tables:
        assert {name: t.schema.field(name).type for name in t.schema.names} == expected
        hf = json.loads(t.schema.metadata[b"huggingface"])["info"]["features"]
        assert hf["observation.state"]["length"] == n and hf["timestamp"]["dtype"] == "float32"
    data = pa.concat_tables(tables)
    assert data.num_rows == info["total_frames"]
    assert data.column("index").to_pylist() == list(range(info["total_frames"]))
    tasks = pq.read_table(dataset / "meta/tasks.parquet")
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    task_of = dict(zip(tasks.column("task_index").to_pylist(), tasks.column("task").to_pylist(),
                       strict=True))  # fmt: skip
    episodes = pq.read_table(next((dataset / "meta/episodes").glob("*/*.parquet"))).to_pylist()
    assert [e["episode_index"] for e in episodes] == list(range(10))
    for e, ep in enumerate(episodes):
        rows = data.filter(pa.compute.equal(data.column("episode_index"), e))
        assert ep["length"] == rows.num_rows == LENGTHS[e]
        assert ep["dataset_to_index"] - ep["dataset_from_index"] == LENGTHS[e]
        assert rows.column("index")[0].as_py() == ep["dataset_from_index"]
        assert rows.column("frame_index").to_pylist() == list(range(LENGTHS[e]))
        ts = np.asarray(rows.column("timestamp"))
        assert np.all(np.abs(np.diff(ts) - 1 / FPS) <= 1e-4)  # lerobot's tolerance_s
        robot = np.asarray(rows.column("observation.robot_time"))
        assert robot[0] == pytest.approx(100.0 + e + 0.001) and np.all(np.diff(robot) > 0)
        assert ep["tasks"] == [TASKS[e % 2]]
        assert {task_of[i] for i in rows.column("task_index").to_pylist()} == {TASKS[e % 2]}
        path = info["data_path"].format(
            chunk_index=ep["data/chunk_index"], file_index=ep["data/file_index"]
        )
        assert (dataset / path).exists()
        state = np.stack(rows.column("observation.state").to_numpy(zero_copy_only=False))
        assert state[3] == pytest.approx(np.full(n, 0.03 + e), abs=1e-6)
        for key in ("observation.state", "timestamp", "observation.images.left_eye"):
            assert {k.split("/")[-1] for k in ep if k.startswith(f"stats/{key}/")} >= STAT_KEYS


def test_stats_json(dataset: Path) -> None:
    stats = json.loads((dataset / "meta/stats.json").read_text())
    info = info_of(dataset)
    assert set(stats) == set(info["features"])
    for s in stats.values():
        assert set(s) == STAT_KEYS
    st = stats["observation.state"]
    assert st["count"] == [sum(LENGTHS)]
    assert st["min"][0] == pytest.approx(0.0) and st["max"][0] == pytest.approx(9 + 0.06)
    img = stats["observation.images.left_eye"]
    assert np.asarray(img["mean"]).shape == (3, 1, 1)
    assert 0 <= np.min(img["min"]) <= np.max(img["max"]) <= 1


def test_videos_decode_in_step_with_the_rows(dataset: Path) -> None:
    info = info_of(dataset)
    episodes = pq.read_table(next((dataset / "meta/episodes").glob("*/*.parquet"))).to_pylist()
    for e, ep in enumerate(episodes):
        for i, cam in enumerate(("left_eye", "camera_r")):
            key = f"observation.images.{cam}"
            path = dataset / info["video_path"].format(
                video_key=key,
                chunk_index=ep[f"videos/{key}/chunk_index"],
                file_index=ep[f"videos/{key}/file_index"],
            )
            start = ep[f"videos/{key}/from_timestamp"]
            assert ep[f"videos/{key}/to_timestamp"] - start == pytest.approx(LENGTHS[e] / FPS)
            with av.open(str(path)) as f:
                frames = list(f.decode(video=0))
            assert len(frames) == LENGTHS[e]
            for k, frame in enumerate(frames):
                # the row's timestamp k / fps, plus the episode's start in the file,
                # is the frame's presentation time: how lerobot finds it
                t = Fraction(frame.pts) * frame.time_base
                assert abs(float(t) - (start + k / FPS)) < 1e-4
                rgb = frame.to_ndarray(format="rgb24")
                assert rgb.shape == (H, W, 3)
                assert abs(float(rgb.mean()) - level(e, k, i)) < 6, (e, cam, k)


def test_append_discard_and_bad_frames_change_nothing(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    make(root, [5, 4])
    before = (root / "meta/info.json").read_bytes()
    ds = Dataset(root, layout=Layout("grippers", CAMS), fps=FPS)
    ep = ds.episode("pick up the box")
    n = ds.layout.size
    img = {c.name: np.zeros((H, W, 3), np.uint8) for c in CAMS}
    with pytest.raises(ValueError, match="state must have"):
        ep.add(np.zeros(n - 1), np.zeros(n), 1.0, img)
    with pytest.raises(ValueError, match="lacks the cameras camera_r"):
        ep.add(np.zeros(n), np.zeros(n), 1.0, {"left_eye": img["left_eye"]})
    ep.add(np.zeros(n), np.zeros(n), 1.0, img)
    ep.discard()
    assert (root / "meta/info.json").read_bytes() == before
    assert not list((root / "data").glob("*/file-002.parquet"))
    assert not list((root / ".parts").glob("*")) if (root / ".parts").exists() else True
    make(root, [3], first=2)  # appends: episode 2
    info = info_of(root)
    assert info["total_episodes"] == 3 and info["total_frames"] == 12
    assert pq.read_table(root / "data/chunk-000/file-002.parquet").column("index").to_pylist() == [
        9,
        10,
        11,
    ]
    with pytest.raises(DatasetError, match="fps 30, not 15"):
        Dataset(root, layout=Layout("grippers", CAMS), fps=15)
    with pytest.raises(DatasetError, match="features"):
        Dataset(root, layout=Layout("hands", CAMS), fps=FPS)
    with pytest.raises(DatasetError, match="task must be one line"):
        ds.episode("two\nlines")
    with pytest.raises(LayoutError, match="camera name"):
        Camera("../up", W, H)
