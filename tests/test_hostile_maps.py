"""Hostile map files: real files in a temporary map folder, read by the real store and
through a real gateway. Each is refused by its size or its fields before anything is
parsed or allocated, listing never blocks or reads an image, and a listed map is one
the navigator accepts (one limit: backends/navstack/map_limits.py)."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from backends.navstack.costmap import Costmap
from backends.navstack.map_limits import MAX_SIDE_CELLS, MAX_YAML_BYTES
from backends.navstack.map_store import FREE, GridMap, MapError, MapStore
from backends.sim import SimBackend
from gateway.client import Robot, connect
from gateway.server import Gateway

from .conftest import free_port, locator

BILLION_LAUGHS = "\n".join(
    ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    + [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 8)]
    + ["image: *a7", "resolution: 0.05", "origin: [0, 0, 0]"]
)


def yaml_text(image: str = "m.pgm", resolution: str = "0.05", origin: str = "[0, 0, 0]") -> str:
    return f"image: {image}\nmode: trinary\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"


def pgm(w: int, h: int, fill: int = 254, cut: int = 0) -> bytes:
    data = f"P5\n{w} {h}\n255\n".encode() + bytes([fill]) * (w * h)
    return data[: len(data) - cut] if cut else data


def hostile(folder: Path) -> dict[str, str]:
    """Writes the hostile maps into ``folder``: name -> what its refusal says."""
    (folder / "laughs.yaml").write_text(BILLION_LAUGHS)
    (folder / "anchor.yaml").write_text(yaml_text("&i m.pgm"))
    (folder / "huge.yaml").write_text(yaml_text("huge.pgm"))
    # a legal-looking header for 5000 x 5000 cells: refused from its first bytes
    (folder / "huge.pgm").write_bytes(pgm(5000, 5000, cut=25_000_000 - 10))
    (folder / "wide.yaml").write_text(yaml_text("wide.pgm", resolution="0.2"))
    (folder / "wide.pgm").write_bytes(pgm(1500, 10))  # 300 m across
    (folder / "tiny_res.yaml").write_text(yaml_text("ok.pgm", resolution="1e-300"))
    (folder / "huge_res.yaml").write_text(yaml_text("ok.pgm", resolution="1e300"))
    (folder / "text_res.yaml").write_text(yaml_text("ok.pgm", resolution="fine"))
    (folder / "bool_res.yaml").write_text(yaml_text("ok.pgm", resolution="true"))
    (folder / "list_image.yaml").write_text(yaml_text("[1, 2]"))
    (folder / "short_origin.yaml").write_text(yaml_text("ok.pgm", origin="[1, 2]"))
    (folder / "far_origin.yaml").write_text(yaml_text("ok.pgm", origin="[1e300, 0, 0]"))
    (folder / "big.yaml").write_text(yaml_text("ok.pgm") + "#" * MAX_YAML_BYTES)
    (folder / "cut.yaml").write_text(yaml_text("cut.pgm"))
    (folder / "cut.pgm").write_bytes(pgm(100, 100, cut=7))
    (folder / "ok.pgm").write_bytes(pgm(100, 100))
    os.mkfifo(folder / "fifo.yaml")
    (folder / "fifo_image.yaml").write_text(yaml_text("fifo_image.pgm"))
    os.mkfifo(folder / "fifo_image.pgm")
    (folder / "good.yaml").write_text(yaml_text("ok.pgm"))
    return {
        "laughs": "anchors and aliases",
        "anchor": "anchors and aliases",
        "huge": "5000 x 5000",
        "wide": "300 m across",
        "tiny_res": "resolution 1e-300",
        "huge_res": "resolution 1e+300",
        "text_res": "resolution must be a number",
        "bool_res": "resolution must be a number",
        "list_image": "image must be a file name",
        "short_origin": "origin must be [x, y, yaw]",
        "far_origin": "origin must be within",
        "big": "over the",
        "cut": "incomplete",
        "fifo": "not a regular file",
        "fifo_image": "not a regular file",
    }


def test_the_store_refuses_each_hostile_map_by_its_rule(tmp_path: Path) -> None:
    refusals = hostile(tmp_path)
    store = MapStore(tmp_path)
    t0 = time.monotonic()
    assert store.names() == ["good"]  # and it returned: a FIFO never blocks it
    assert time.monotonic() - t0 < 10.0
    for name, why in refusals.items():
        with pytest.raises(MapError, match=why.replace("[", r"\[").replace("+", r"\+")):
            store.load(name)
    assert store.load("good").width == 100


def test_a_listed_map_is_one_the_navigator_accepts(tmp_path: Path) -> None:
    """The store's limit is the navigator's: the largest map the store lists builds a
    costmap, and one cell more is refused by both, in the same words."""
    store = MapStore(tmp_path)
    side = MAX_SIDE_CELLS
    (tmp_path / "edge.yaml").write_text(yaml_text("edge.pgm", resolution="0.1"))
    (tmp_path / "edge.pgm").write_bytes(pgm(side, 2))  # 200 m at 10 cm
    (tmp_path / "over.yaml").write_text(yaml_text("over.pgm", resolution="0.1"))
    (tmp_path / "over.pgm").write_bytes(pgm(side + 1, 2))
    assert store.names() == ["edge"]
    Costmap(store.load("edge"))
    with pytest.raises(MapError, match=f"{side + 1} x 2 cells"):
        store.load("over")
    with pytest.raises(ValueError, match=f"{side + 1} x 2 cells"):
        GridMap(np.full((2, side + 1), FREE, np.int8), 0.1)
    with pytest.raises(ValueError, match="resolution 1e-300"):
        GridMap(np.full((2, 2), FREE, np.int8), 1e-300)


@pytest.fixture(scope="module")
def gateway(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Robot, Path]]:
    state = tmp_path_factory.mktemp("state")
    port = free_port()
    gw = Gateway(SimBackend(speed=0.0), listen=[locator(port)], state_dir=state)
    try:
        with connect(locator(port), timeout=30) as robot:
            yield robot, state
    finally:
        gw.close()


def test_a_gateway_lists_and_refuses_hostile_maps_and_keeps_its_own(
    gateway: tuple[Robot, Path],
) -> None:
    robot, state = gateway
    refusals = hostile(state / "maps")
    t0 = time.monotonic()
    assert robot.call("/map_manager/get_map_list", timeout=20).map_list == ["good", "room"]
    assert time.monotonic() - t0 < 20.0
    for name, why in refusals.items():
        r = robot.call("/map_manager/load_map", {"map_name": name}, timeout=20)
        assert not r.success and why in r.message, (name, r.message)
    assert robot.call("/map_manager/get_map_name").data == "room"
    info = robot.call("/map_manager/get_current_map_info")
    assert info.success and info.map_name == "room"
