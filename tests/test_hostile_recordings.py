"""Hostile recordings: real MCAP files made in a temporary folder, played by the real
``rgw play`` at a real gateway. Whatever a file says its channels are, ``--commands``
into a live robot sends only the catalog's command topics; keys that are no plain key,
bodies that do not decode and chunks over the limit are skipped or refused with a
count and a message, never a traceback; a decompression bomb is refused from its
declared size, before anything is inflated."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, DataEnd, Footer, Header, Schema
from mcap.writer import CompressionType, Writer

from backends import NullBackend
from gateway.server import Gateway
from gateway.transport import Node

from .conftest import ROOT, free_port, locator, wait_until

MAGIC = b"\x89MCAP0\r\n"
JOINTS = {"header": {"frame_id": "FAKE"}, "name": ["FAKE"], "position": [1.0]}
COLLISION = {"level": "error", "code": "collision", "source": "/FAKE", "message": "FAKE"}
TWIST = {"linear": {"x": 0.0}, "angular": {"z": 0.0}}


def rgw(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def write_mcap(path: Path, channels: list[tuple[str, dict[str, str], list[bytes]]]) -> None:
    """A file of ``channels`` (topic, metadata, bodies), as a crafted file would be:
    the metadata is whatever the author says."""
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="hostile")
        sid = w.register_schema("x", "jsonschema", b"{}")
        t = 1_000_000_000
        for topic, meta, bodies in channels:
            cid = w.register_channel(topic, "json", sid, meta)
            for b in bodies:
                t += 1_000_000
                w.add_message(cid, t, b, t)
        w.finish()  # type: ignore[no-untyped-call]


def bomb(path: Path, size: int) -> int:
    """A file with one zstd chunk that holds one message of ``size`` zero bytes and no
    summary: a few kB on disk. Returns the chunk's declared uncompressed size."""

    def rec(r: Any) -> bytes:
        b = RecordBuilder()
        r.write(b)
        out: bytes = b.end()  # type: ignore[no-untyped-call]
        return out

    head = struct.pack("<BQHQQQ", 0x05, 2 + 8 + 8 + 8 + size, 1, 0, 1, 1)
    z = zstandard.ZstdCompressor().compressobj()
    parts = [z.compress(head)]
    zero = bytes(1 << 20)
    for _ in range(size >> 20):
        parts.append(z.compress(zero))
    parts.append(z.flush())
    comp = b"".join(parts)
    total = len(head) + size
    chunk = struct.pack("<QQQI", 1, 1, total, 0)
    chunk += struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", len(comp)) + comp
    with path.open("wb") as f:
        f.write(MAGIC)
        f.write(rec(Header(profile="", library="bomb")))
        f.write(rec(Schema(id=1, name="x", encoding="jsonschema", data=b"{}")))
        f.write(
            rec(
                Channel(
                    id=1,
                    topic="/feedback/odom",
                    message_encoding="json",
                    schema_id=1,
                    metadata={"kind": "pub"},
                )
            )
        )
        f.write(struct.pack("<BQ", 0x06, len(chunk)) + chunk)
        f.write(rec(DataEnd(data_section_crc=0)))
        f.write(rec(Footer(summary_start=0, summary_offset_start=0, summary_crc=0)))
        f.write(MAGIC)
    return total


@pytest.fixture(scope="module")
def live() -> Iterator[int]:
    port = free_port()
    g = Gateway(NullBackend(), listen=[locator(port)])
    try:
        yield port
    finally:
        g.close()


class Listener:
    """Every sample on ``keys`` of a session connected to the gateway."""

    def __init__(self, port: int, keys: list[str]) -> None:
        self.node = Node.open(mode="client", connect=[locator(port)])
        self.got: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._subs: list[Any] = [self.node.session.declare_subscriber(k, self._on) for k in keys]

    def _on(self, s: zenoh.Sample) -> None:
        with self._lock:
            self.got.append((str(s.key_expr), s.payload.to_bytes()))

    def seen(self) -> set[str]:
        with self._lock:
            return {k for k, _ in self.got}

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self.node.close()


def test_commands_into_a_live_robot_are_only_the_catalogs_command_topics(
    live: int, tmp_path: Path
) -> None:
    """A file that calls its joint states and collision events commands (kind ``sub``,
    a key of its choosing) sends none of them to a live robot; its real command topic
    goes through."""
    path = tmp_path / "spoof.mcap"
    js, ev, tw = (json.dumps(x).encode() for x in (JOINTS, COLLISION, TWIST))
    sub = {"kind": "sub", "qos": "command"}
    write_mcap(
        path,
        [
            ("/feedback/joint_sim", {**sub, "key": "feedback/joint_sim"}, [js] * 30),
            ("/_gateway/events", {**sub, "key": "_gateway/events"}, [ev] * 30),
            ("/feedback/odom", {**sub, "key": "feedback/joint_sim"}, [js] * 30),
            ("/control/cmd_vel", {"kind": "pub", "key": "feedback/joint"}, [tw] * 30),
        ],
    )
    lis = Listener(live, ["feedback/**", "_gateway/events", "control/cmd_vel"])
    try:
        out = rgw(
            "play", str(path), "-e", locator(live), "--namespace", "", "--commands", "--rate", "20"
        )
        assert out.returncode == 0, out.stderr
        assert "sending its commands only" in out.stderr
        assert wait_until(lambda: "control/cmd_vel" in lis.seen(), 10), lis.seen()
        time.sleep(0.5)
        with lis._lock:
            fake = [(k, b) for k, b in lis.got if b"FAKE" in b]
            sent = [k for k, _ in lis.got if k == "control/cmd_vel"]
        assert not fake, fake[:3]
        assert len(sent) == 30
    finally:
        lis.close()


def test_bad_keys_and_bodies_are_skipped_with_a_count(live: int, tmp_path: Path) -> None:
    path = tmp_path / "bad.mcap"
    odom = json.dumps({"header": {"frame_id": "odom"}}).encode()
    write_mcap(
        path,
        [
            ("/a//b", {"kind": "pub"}, [odom] * 3),
            ("**", {"kind": "pub"}, [odom] * 3),
            ("/x/*/y", {"kind": "pub"}, [odom] * 3),
            ("/q?x=1", {"kind": "pub"}, [odom] * 3),
            ("/feedback/odom", {"kind": "pub"}, [b"\xff not json", b"{", odom, odom]),
        ],
    )
    lis = Listener(live, ["replay/**"])
    try:
        out = rgw("play", str(path), "-e", locator(live), "--rate", "20")
        assert out.returncode == 0, out.stderr
        assert "Traceback" not in out.stderr
        assert "skipped 2 messages whose body is not JSON" in out.stderr, out.stderr
        assert "12 messages on topics that are no plain key" in out.stderr, out.stderr
        assert wait_until(
            lambda: sum(k == "replay/feedback/odom" for k, _ in list(lis.got)) == 2, 10
        ), lis.got
        assert all(
            k.startswith("replay/") and "*" not in k and "//" not in k for k in lis.seen()
        ), lis.seen()
    finally:
        lis.close()


def test_a_decompression_bomb_is_refused_from_its_declared_size(live: int, tmp_path: Path) -> None:
    from gateway.record.mcapfile import MAX_CHUNK_BYTES

    path = tmp_path / "bomb.mcap"
    declared = bomb(path, 1 << 30)
    assert path.stat().st_size < 100_000 and declared > MAX_CHUNK_BYTES
    info = rgw("play", "--info", str(path), timeout=60)
    assert info.returncode == 1 and "Traceback" not in info.stdout + info.stderr
    assert f"a chunk of {declared:,} bytes uncompressed" in info.stdout, info.stdout
    out = rgw("play", str(path), "-e", locator(live), timeout=60)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "a chunk of" in out.stderr, out.stderr
    # a chunk that lies about its size is cut at the size it declares
    small = tmp_path / "liar.mcap"
    bomb(small, 8 << 20)
    data = bytearray(small.read_bytes())
    at = data.index(b"zstd") - 4 - 4 - 8  # the chunk's uncompressed_size field
    struct.pack_into("<Q", data, at, 1000)
    small.write_bytes(bytes(data))
    info = rgw("play", "--info", str(small), timeout=60)
    assert info.returncode == 1 and "not the 1,000 it declares" in info.stdout, info.stdout
