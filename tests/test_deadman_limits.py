"""What a dead-man token lets a client do, bounded: a flood of vanishing tokens writes a
few log lines and a count (each still an event), and a read-only gateway ignores
tokens altogether (an anonymous client cannot make it hold the robot)."""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Iterator
from typing import Any

import msgspec
import pytest
import zenoh

from backends import NullBackend
from gateway.server import Gateway
from gateway.transport.keys import client_token

from .conftest import free_port, locator, wait_until


class Peer:
    """A plain Zenoh session at the gateway, collecting ``_gateway/events``."""

    def __init__(self, port: int) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([locator(port)]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.events: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber("_gateway/events", self._on)

    def _on(self, s: zenoh.Sample) -> None:
        with self._lock:
            self.events.append(msgspec.msgpack.decode(s.payload.to_bytes()))

    def lost(self) -> int:
        with self._lock:
            return sum(e["code"] == "client_lost" for e in self.events)

    def drop_tokens(self, n: int) -> None:
        """Declare ``n`` dead-man tokens of distinct client ids, then drop them all."""
        tokens = [self.session.liveliness().declare_token(client_token(f"c{i}")) for i in range(n)]
        for t in tokens:
            t.undeclare()

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


@pytest.fixture
def gateway(request: pytest.FixtureRequest) -> Iterator[tuple[Gateway, int]]:
    port = free_port()
    g = Gateway(NullBackend(), listen=[locator(port)], read_only=request.param)
    try:
        yield g, port
    finally:
        g.close()


@pytest.mark.parametrize("gateway", [False], indirect=True)
def test_a_flood_of_vanishing_tokens_logs_a_few_lines_and_a_count(
    gateway: tuple[Gateway, int], caplog: pytest.LogCaptureFixture
) -> None:
    _, port = gateway
    peer = Peer(port)
    try:
        with caplog.at_level(logging.INFO):
            peer.drop_tokens(200)
            assert wait_until(lambda: peer.lost() == 200, 30), peer.lost()
        lines = [r for r in caplog.records if "vanished (stop_on_loss)" in r.getMessage()]
        assert 1 <= len(lines) <= 10, f"{len(lines)} lines for 200 vanished clients"
    finally:
        peer.close()


@pytest.mark.parametrize("gateway", [True], indirect=True)
@pytest.mark.slow
def test_a_read_only_gateway_ignores_dead_man_tokens(gateway: tuple[Gateway, int]) -> None:
    _, port = gateway
    peer = Peer(port)
    try:
        peer.drop_tokens(3)
        assert not wait_until(lambda: peer.lost() > 0, 3.0), peer.events
    finally:
        peer.close()
