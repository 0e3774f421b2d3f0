"""Bad input sent to the gateway in front of the stand-in robot: every input refused by
the front gateway, no crash, and nothing reaches the robot's graph.

The fuzz is ``bench/fuzz.py``'s (``tests/fuzzing.py``: raw bytes, arbitrary JSON and
MessagePack, valid messages with one field broken or an unknown field added), at least
10,000 invalid inputs over every command topic, service and action of the plain names.
What reaches the robot is counted on its side: a ROS node of this test on the robot's
domain subscribes to every command topic; the stand-in's own Zenoh lists every goal its
action servers took; and the front gateway says what it forwarded when it stops.
"""

from __future__ import annotations

import json
import math
import os
import re
import threading
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

import schemas as S

from .conftest import wait_until
from .fuzzing import Prober, Target, expected, payloads, targets
from .standin import StandIn

DOMAIN = 101 + (os.getpid() + 50) % 100
INPUTS = 10_000
BATCH = 50


def session(locator: str) -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([locator]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


class GraphSpy:
    """A ROS node on the robot's domain, counting every message on its command topics."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from gateway.ros2.bridge import qos_for
        from gateway.ros2.convert import ros_class

        self.counts: Counter[str] = Counter()
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node("fuzz_graph_spy", context=self.context)
        for e in S.ENDPOINTS:
            if e.kind == "sub":
                self.node.create_subscription(
                    ros_class(e.type),
                    e.name,
                    lambda _m, n=e.name: self.counts.update([n]),
                    qos_for(e.qos),
                )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.1)

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path) -> Iterator[StandIn]:
    st = StandIn(tmp_path_factory.mktemp("fuzz_standin"), DOMAIN, "--no-cameras")
    try:
        st.start()
        yield st
    finally:
        st.stop()


def test_fuzz_through_the_front_gateway_reaches_nothing(standin: StandIn) -> None:
    spy = GraphSpy(DOMAIN)
    front, sim = session(standin.front_locator), session(standin.sim.locator)
    goals: list[Any] = []
    status_subs = [
        sim.declare_subscriber(f"{e.name.lstrip('/')}/_action/status", goals.append)
        for e in S.ENDPOINTS
        if e.kind == "act"
    ]
    prober = Prober(front)
    sent: Counter[str] = Counter()
    problems: list[str] = []
    ts = targets("plain")
    # batches per endpoint: about 80 % of the generated inputs are invalid (sent)
    per = max(1, math.ceil(INPUTS / (0.7 * len(ts) * BATCH)))

    def fuzz(t: Target) -> None:
        @settings(
            max_examples=per, deadline=None, database=None, suppress_health_check=list(HealthCheck)
        )
        @given(data=st.data())
        def one(data: st.DataObject) -> None:
            batch = data.draw(st.lists(payloads(t.type_), min_size=BATCH, max_size=BATCH))
            invalid = [(p, e) for p, e in batch if expected(t, p, e) is not None]
            sent[t.kind] += len(invalid)
            problems.extend(prober.probe_batch(t, invalid))

        one()

    try:
        for t in ts:
            fuzz(t)
        assert standin.front is not None and standin.front.proc.poll() is None, "front crashed"
        assert standin.bridge is not None and standin.bridge.proc.poll() is None
        fuzzed = dict(spy.counts)
        # the front still serves: a valid call and a valid command go through after all of
        # it, and the spy sees the command (it would have seen a fuzzed one)
        replies = list(front.get("map_manager/get_map_name", timeout=20))
        assert replies and replies[0].ok is not None
        zero = msgspec.msgpack.encode({"linear": {"x": 0.0}, "angular": {"z": 0.0}})
        front.put("control/cmd_vel", zero, encoding=zenoh.Encoding("application/msgpack"))
        assert wait_until(lambda: spy.counts["/control/cmd_vel"] >= 1, timeout=20)
    finally:
        prober.close()
        for s in status_subs:
            s.undeclare()
        spy_counts = dict(spy.counts)
        spy.close()
        front.close()
        sim.close()
    total = sum(sent.values())
    assert total >= INPUTS, sent
    assert problems == [], problems[:20]
    assert fuzzed == {}, fuzzed  # no fuzzed command reached the robot's graph
    assert spy_counts == {"/control/cmd_vel": 1}, spy_counts
    listed = {g for s in goals for g in _goal_ids(s)}
    assert listed == set(), listed  # no goal reached the robot's action servers
    log = standin.front.stop() if standin.front is not None else ""
    standin.front = None
    forwarded = re.search(r"forwarded to the robot: (\d+) commands, (\d+) calls, (\d+) goals", log)
    assert forwarded is not None, log[-3000:]
    # the valid call and command above are all that was forwarded
    assert forwarded.groups() == ("1", "1", "0"), forwarded.group(0)
    print(f"{total} invalid inputs {dict(sent)}; the robot's graph received {fuzzed or 0}")


def _goal_ids(sample: Any) -> list[str]:
    body = msgspec.msgpack.decode(sample.payload.to_bytes())
    return [str(g.get("goal_id", "")) for g in body.get("status_list", [])]
