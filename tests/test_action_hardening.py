"""Issue 9's transport items, each against real Zenoh on loopback: a repeated goal_id
does not jam the motion queue (1), wildcard queries change nothing (4), goals in flight
are capped without a thread each and finished ones retire from the status list (8), and
deep nesting is refused as malformed (9)."""

from __future__ import annotations

import gc
import json
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

import schemas as S
from backends import NullBackend
from backends.pinocchio import PinocchioBackend
from gateway.client import Robot, connect
from gateway.server import Gateway
from gateway.transport import (
    CODEC,
    ActionClient,
    ActionServer,
    GoalRejected,
    Node,
    PayloadError,
    ServerGoal,
    ServiceError,
)

from .conftest import free_port, locator, wait_until

MOVE = "/control/move_robot_sim"


def raw_session(port: int) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([locator(port)]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def replies(s: zenoh.Session, key: str, payload: bytes | None = None) -> list[dict[str, Any]]:
    out = []
    for r in s.get(key, payload=payload, timeout=5):
        body = (r.ok or r.err).payload.to_bytes()  # type: ignore[union-attr]
        try:
            d = msgspec.msgpack.decode(body)
        except msgspec.DecodeError:
            d = json.loads(body)
        out.append({"ok": r.ok is not None, "key": str(r.ok.key_expr) if r.ok else "", **d})
    return out


# --- 1. a repeated goal_id -----------------------------------------------------------------


@pytest.fixture(scope="module")
def pin(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[int, Robot]]:
    port = free_port()
    gw = Gateway(
        PinocchioBackend(speed=0), listen=[locator(port)], state_dir=tmp_path_factory.mktemp("p")
    )
    try:
        with connect(locator(port), timeout=20) as robot:
            yield port, robot
    finally:
        gw.close()


def test_a_repeated_goal_id_does_not_jam_the_queue(pin: tuple[int, Robot]) -> None:
    _, robot = pin
    client = ActionClient(robot.node, MOVE, S.MoveRobot)
    goal = S.MoveRobot_Goal(type="MoveJoint", motion_group="Torso", target=[0.02, -0.04, 0.02])
    gid = uuid.uuid4().hex
    first = client.send_goal(goal, goal_id=gid)
    with pytest.raises(GoalRejected, match="already in use"):
        client.send_goal(goal, goal_id=gid)  # a client retrying after a lost reply
    assert first.result(timeout=30).result.success
    home = S.MoveRobot_Goal(type="MoveJoint", motion_group="Torso", target=[0.0, 0.0, 0.0])
    later = client.send_goal(home)  # before the fix: accepted, and never ran
    res = later.result(timeout=30)
    assert res.status == S.STATUS_SUCCEEDED and res.result.success


def test_every_refusal_leaves_the_queue_free(pin: tuple[int, Robot]) -> None:
    """Refused for a bad goal, a bad goal_id, a duplicate: the next motion still runs."""
    port, robot = pin
    key = f"{MOVE.lstrip('/')}/_action/send_goal"
    s = raw_session(port)
    try:
        goal = {"type": "MoveJoint", "motion_group": "Torso", "target": [0.01, 0.0, 0.0]}
        bad = [
            {"goal_id": "not-a-uuid", "goal": goal},
            {"goal_id": uuid.uuid4().hex, "goal": {**goal, "target": [9.0, 0.0, 0.0]}},
            {"goal_id": uuid.uuid4().hex, "goal": {**goal, "motion_group": "Nose"}},
        ]
        for req in bad:
            (r,) = replies(s, key, json.dumps(req).encode())
            assert r["accepted"] is False and r["message"], r
    finally:
        s.close()
    res = robot.action("/control/move_robot", {**goal, "target": [0.0, 0.0, 0.0]}, timeout=30)
    assert res.result.success


# --- 4. wildcard queries ---------------------------------------------------------------------


@pytest.fixture
def null_gw(tmp_path: Path) -> Iterator[tuple[int, Robot]]:
    port = free_port()
    gw = Gateway(NullBackend(), listen=[locator(port)], state_dir=tmp_path)
    try:
        with connect(locator(port), timeout=20) as robot:
            yield port, robot
    finally:
        gw.close()


def test_wildcard_queries_change_nothing(null_gw: tuple[int, Robot]) -> None:
    port, robot = null_gw
    fb: list[Any] = []
    goal = robot.send_goal(
        "/supervisor/change_system_mode", {"target_mode": {"mode": 1}}, on_feedback=fb.append
    )
    assert wait_until(lambda: fb, 5)
    s = raw_session(port)
    try:
        everything = replies(s, "**")  # what a Zenoh explorer does: no payload
        by_prefix = replies(s, "supervisor/**")
    finally:
        s.close()
    res = goal.result(timeout=30)
    assert res.status == S.STATUS_SUCCEEDED  # before the fix: CANCELED by an empty cancel_goal
    info = [r for r in everything if r["ok"] and r["key"] == "_gateway/info"]
    assert len(info) == 1 and info[0]["backend"] == "none"  # info may answer wildcards
    refused = [r for r in everything + by_prefix if not r["ok"]]
    assert refused and all(r["code"] == "bad_key" for r in refused), refused
    assert any("exact key" in r["message"] for r in refused)
    assert not [r for r in everything + by_prefix if r["ok"] and r["key"] != "_gateway/info"]


# --- 8. goals in flight ------------------------------------------------------------------------


@pytest.fixture
def pair(port: int) -> Iterator[tuple[Node, Node]]:
    with (
        Node.open(listen=[locator(port)]) as server,
        Node.open(mode="client", connect=[locator(port)]) as client,
    ):
        yield server, client


def test_goals_in_flight_are_capped_without_a_thread_each(pair: tuple[Node, Node]) -> None:
    server, client = pair
    release = threading.Event()

    def execute(goal: ServerGoal) -> msgspec.Struct:
        release.wait(30)
        return S.ChangeSystemMode_Result(success=True)

    ActionServer(server, "/supervisor/change_system_mode", S.ChangeSystemMode, execute)
    cli = ActionClient(client, "/supervisor/change_system_mode", S.ChangeSystemMode)
    assert wait_until(lambda: _reachable(cli), 5)
    threads0 = threading.active_count()
    accepted, refused = [], []
    goal = S.ChangeSystemMode_Goal(target_mode=S.SystemMode.of(1))
    for _ in range(80):
        try:
            accepted.append(cli.send_goal(goal))
        except GoalRejected as e:
            refused.append(e.message)
    assert len(accepted) == 32 and len(refused) == 48  # the cap, and the reason
    assert "32 goals in flight" in refused[0]
    assert threading.active_count() - threads0 <= 32 + 4  # the pool, a timer, a service worker
    release.set()
    assert all(g.result(timeout=10).status == S.STATUS_SUCCEEDED for g in accepted)
    assert cli.send_goal(goal).result(timeout=10).status == S.STATUS_SUCCEEDED  # room again


@pytest.mark.slow
def test_finished_goals_retire_from_the_status_list(pair: tuple[Node, Node]) -> None:
    server, client = pair
    ActionServer(
        server,
        "/supervisor/change_system_mode",
        S.ChangeSystemMode,
        lambda g: S.ChangeSystemMode_Result(success=True),
    )
    cli = ActionClient(client, "/supervisor/change_system_mode", S.ChangeSystemMode)
    lengths: list[int] = []

    def on_status(sample: zenoh.Sample) -> None:
        arr = CODEC.decode(sample.payload.to_bytes(), S.GoalStatusArray, "msgpack")
        lengths.append(len(arr.status_list))

    client._keep(client.session.declare_subscriber(cli.key("status"), on_status))
    assert wait_until(lambda: _reachable(cli), 5)
    goal = S.ChangeSystemMode_Goal(target_mode=S.SystemMode.of(1))
    for _ in range(150):
        assert cli.send_goal(goal).result(timeout=10).status == S.STATUS_SUCCEEDED
    time.sleep(1.2)  # past the linger of the last one
    cli.send_goal(goal).result(timeout=10)
    assert wait_until(lambda: len(lengths) > 300, 5)
    # before the fix every publication listed every goal so far: up to 151
    assert max(lengths) < 40 and lengths[-1] <= 2, (max(lengths), lengths[-5:])


@pytest.mark.slow
def test_ended_goals_are_kept_as_small_records_and_capped(pair: tuple[Node, Node]) -> None:
    # the 30-minute soak's RSS grew with every goal until 1,000 had ended: each was kept
    # as the ServerGoal that ran it (two Events, their Conditions, locks: ~4 kB)
    server, client = pair
    srv = ActionServer(
        server,
        "/supervisor/change_system_mode",
        S.ChangeSystemMode,
        lambda g: S.ChangeSystemMode_Result(success=True, message=g.goal_id),
        retain=40,
    )
    cli = ActionClient(client, "/supervisor/change_system_mode", S.ChangeSystemMode)
    assert wait_until(lambda: _reachable(cli), 5)
    goal = S.ChangeSystemMode_Goal(target_mode=S.SystemMode.of(1))
    ids = []
    for _ in range(100):
        g = cli.send_goal(goal)
        assert g.result(timeout=10).status == S.STATUS_SUCCEEDED
        ids.append(g.goal_id)

    def handles() -> int:
        gc.collect()
        return sum(isinstance(o, ServerGoal) and o._server is srv for o in gc.get_objects())

    assert wait_until(lambda: handles() == 0, 5), handles()  # before the fix: 40
    assert srv.goals() == []

    def result(gid: str) -> S.GetResultResponse:
        req = S.GetResultRequest(goal_id=gid)
        return client.query(cli.key("get_result"), S.GetResultResponse, req)

    # the last 40 still answer get_result, cancel and a reused goal_id as ended goals
    late = result(ids[-40])
    assert late.status == S.STATUS_SUCCEEDED and late.result["message"] == ids[-40]
    cancel = client.query(
        cli.key("cancel_goal"), S.CancelGoalResponse, S.CancelGoalRequest(goal_id=ids[-1])
    )
    assert cancel.return_code == S.CANCEL_TERMINATED
    with pytest.raises(GoalRejected, match="already in use"):
        cli.send_goal(goal, goal_id=ids[-1])
    with pytest.raises(ServiceError, match="no goal") as e:  # older ones are forgotten
        result(ids[-41])
    assert e.value.code == "unknown_goal"


def _reachable(cli: ActionClient) -> bool:
    try:
        cli.cancel(timeout=0.5)
        return True
    except TimeoutError:
        return False


# --- 9. nesting -------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["json", "msgpack"])
def test_deep_nesting_is_refused_as_malformed(null_gw: tuple[int, Robot], fmt: str) -> None:
    port, _ = null_gw
    n = 10_000
    gid = uuid.uuid4().hex
    if fmt == "json":
        deep = b"[" * n + b"]" * n
        body = b'{"goal_id": "%s", "goal": %s}' % (gid.encode(), deep)
        unknown = b'{"backend": "none", "extra": ' + deep + b"}"
    else:
        deep = b"\x91" * n + b"\x90"
        body = b"\x82" + msgspec.msgpack.encode({"goal_id": gid})[1:]
        body += msgspec.msgpack.encode("goal") + deep
        unknown = b"\x81" + msgspec.msgpack.encode("extra") + deep
    s = raw_session(port)
    try:  # the goal is carried as raw bytes: msgspec walks it, and used to blow the stack
        (r,) = replies(s, "supervisor/change_system_mode/_action/send_goal", body)
        assert r["accepted"] is False and "nests deeper" in r["message"], r
    finally:
        s.close()
    # a reply from a rogue peer, read by the SDK: an unknown field is skipped, walked too
    with pytest.raises(PayloadError, match="nests deeper") as exc:
        CODEC.decode(unknown, S.GatewayInfo, fmt)  # type: ignore[arg-type]
    assert exc.value.code == "malformed"
