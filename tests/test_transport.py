"""Topics, services and actions of the transport layer over real Zenoh sessions."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import msgspec
import pytest
import zenoh

import schemas as S
from gateway.transport import (
    CODEC,
    ActionClient,
    ActionServer,
    GoalRejected,
    Node,
    ServerGoal,
    ServiceError,
)

from .conftest import free_port, locator, wait_until


@pytest.fixture
def pair() -> Iterator[tuple[Node, Node]]:
    port = free_port()
    server = Node.open(listen=[locator(port)])
    client = Node.open(mode="client", connect=[locator(port)])
    try:
        yield server, client
    finally:
        client.close()
        server.close()


def _serve_echo(server: Node) -> None:
    server.serve(
        "/map_manager/load_map",
        S.LoadMap,
        lambda r: S.LoadMap_Response(success=True, message=r.map_name),
    )


def _wait_service(client: Node, name: str, srv: S.ServiceType, req: msgspec.Struct) -> object:
    deadline = time.monotonic() + 5
    while True:
        try:
            return client.call(name, srv, req, timeout=0.5)
        except TimeoutError:
            if time.monotonic() > deadline:
                raise


def test_reply_uses_the_encoding_of_the_query(pair: tuple[Node, Node]) -> None:
    server, client = pair
    _serve_echo(server)
    _wait_service(client, "/map_manager/load_map", S.LoadMap, S.LoadMap_Request(map_name="a"))
    for fmt, mime in (("json", "application/json"), ("msgpack", "application/msgpack")):
        body = CODEC.encode(S.LoadMap_Request(map_name="lab_2"), fmt)  # type: ignore[arg-type]
        replies = list(
            client.session.get(
                "map_manager/load_map", payload=body, encoding=zenoh.Encoding(mime), timeout=5
            )
        )
        assert len(replies) == 1
        ok = replies[0].ok
        assert ok is not None and str(ok.encoding) == mime
        resp = CODEC.decode(ok.payload.to_bytes(), S.LoadMap_Response, fmt)  # type: ignore[arg-type]
        assert resp == S.LoadMap_Response(success=True, message="lab_2")


def test_service_errors_name_the_field(pair: tuple[Node, Node]) -> None:
    server, client = pair
    _serve_echo(server)
    _wait_service(client, "/map_manager/load_map", S.LoadMap, S.LoadMap_Request(map_name="a"))
    with pytest.raises(ServiceError) as exc:
        client.query("map_manager/load_map", S.LoadMap_Response, {"map_name": "a b"})
    assert exc.value.field == "map_name" and exc.value.code == "bad_value"
    with pytest.raises(ServiceError) as exc:
        client.query("map_manager/load_map", S.LoadMap_Response, {})
    assert exc.value.code == "missing_field"


def test_a_failing_handler_still_answers(pair: tuple[Node, Node]) -> None:
    server, client = pair

    def broken(req: object) -> msgspec.Struct:
        raise RuntimeError("boom")

    server.serve("/map_manager/get_map_list", S.GetMapList, broken)
    with pytest.raises(ServiceError) as exc:
        deadline = time.monotonic() + 5
        while True:
            try:
                client.call("/map_manager/get_map_list", S.GetMapList, None, timeout=0.5)
            except TimeoutError:
                assert time.monotonic() < deadline
                continue
    assert exc.value.code == "internal" and "boom" in exc.value.message


def test_no_server_is_a_timeout(pair: tuple[Node, Node]) -> None:
    _, client = pair
    t = time.monotonic()
    with pytest.raises(TimeoutError):
        client.call("/map_manager/get_map_list", S.GetMapList, None, timeout=0.5)
    assert time.monotonic() - t < 3


def test_topics_carry_their_encoding_and_json_output(pair: tuple[Node, Node]) -> None:
    server, client = pair
    got: list[zenoh.Sample] = []
    client.session.declare_subscriber("feedback/odom", got.append)
    pub = server.publisher("/feedback/odom", "state")
    json_server = Node(server.session, output_format="json")
    jpub = json_server.publisher("/feedback/odom", "state")
    odom = S.Odometry(child_frame_id="base_footprint")
    assert wait_until(lambda: (pub.put(odom), jpub.put(odom), len(got) >= 4)[-1])
    encodings = {str(s.encoding) for s in got}
    assert encodings == {"application/msgpack", "application/json"}
    for s in got:
        fmt = "json" if "json" in str(s.encoding) else "msgpack"
        assert CODEC.decode(s.payload.to_bytes(), S.Odometry, fmt) == odom  # type: ignore[arg-type]


def test_subscriber_reports_bad_commands(pair: tuple[Node, Node]) -> None:
    server, client = pair
    good: list[S.VelocityCommand] = []
    bad: list[tuple[str, str]] = []
    server.subscribe(
        "/control/cmd_vel",
        S.VelocityCommand,
        good.append,
        on_error=lambda n, e: bad.append((n, e.field)),
    )
    pub = client.publisher("/control/cmd_vel", "command")
    assert wait_until(lambda: (pub.put({"linear": {"x": 0.5}}), bool(good))[-1])
    pub.put({"linear": {"x": 0.5}, "angular": {"z": 9}})
    assert wait_until(lambda: bad)
    assert bad[0] == ("/control/cmd_vel", "angular.z")


# --- actions ------------------------------------------------------------------------


@pytest.fixture
def action_pair(pair: tuple[Node, Node]) -> Iterator[tuple[ActionServer, ActionClient]]:
    server, client = pair
    running = threading.Semaphore(0)

    def execute(goal: ServerGoal) -> msgspec.Struct:
        """Counts up to target mode * 0.1 s, feedback every 50 ms; honours cancel."""
        running.release()
        steps = goal.goal.target_mode.mode * 2 if not goal.goal.startup else 220
        for i in range(steps):
            goal.publish_feedback(
                S.ChangeSystemMode_Feedback(progress=100 * i / steps, status=f"step {i}")
            )
            if goal.wait_cancel(0.05):
                return goal.canceled(S.ChangeSystemMode_Result(message="stopped"))
        return S.ChangeSystemMode_Result(success=True, message=f"done {goal.goal_id}")

    def accept(goal: S.ChangeSystemMode_Goal) -> None:
        if goal.target_mode.mode == 2:
            raise GoalRejected("TELEOPERATION needs a pilot")

    srv = ActionServer(
        server, "/supervisor/change_system_mode", S.ChangeSystemMode, execute, accept=accept
    )
    cli = ActionClient(client, "/supervisor/change_system_mode", S.ChangeSystemMode)
    deadline = time.monotonic() + 5
    while True:  # wait until the action is reachable
        try:
            cli.cancel(timeout=0.5)
            break
        except TimeoutError:
            assert time.monotonic() < deadline
    srv.running = running  # type: ignore[attr-defined]
    yield srv, cli


def _goal(mode: int, startup: bool = False) -> S.ChangeSystemMode_Goal:
    return S.ChangeSystemMode_Goal(target_mode=S.SystemMode.of(mode), startup=startup)


def test_goal_feedback_and_result(action_pair: tuple[ActionServer, ActionClient]) -> None:
    _, cli = action_pair
    seen: list[S.ChangeSystemMode_Feedback] = []
    g = cli.send_goal(_goal(3), on_feedback=seen.append)
    res = g.result(timeout=10)
    assert res.status == S.STATUS_SUCCEEDED
    assert res.result == S.ChangeSystemMode_Result(success=True, message=f"done {g.goal_id}")
    assert wait_until(lambda: len(seen) == 6)
    assert [f.status for f in seen] == [f"step {i}" for i in range(6)]
    assert g.status == S.STATUS_SUCCEEDED


def test_rejected_goal_says_why(action_pair: tuple[ActionServer, ActionClient]) -> None:
    srv, cli = action_pair
    with pytest.raises(GoalRejected, match="needs a pilot"):
        cli.send_goal(_goal(2))
    with pytest.raises(GoalRejected, match=r"goal\.target_mode\.mode: 0 is not one of"):
        cli.send_goal({"target_mode": {"mode": 0}})  # type: ignore[arg-type]
    assert srv.goals() == []


def test_concurrent_goals_and_cancel(action_pair: tuple[ActionServer, ActionClient]) -> None:
    srv, cli = action_pair
    goals = [cli.send_goal(_goal(m)) for m in (1, 3, 4, 4)]
    for _ in goals:
        assert srv.running.acquire(timeout=5)  # type: ignore[attr-defined]
    running = [h for h in srv.goals() if h.is_active]
    assert len(running) == 4  # all four run at once
    resp = goals[2].cancel()
    assert resp.return_code == S.CANCEL_NONE
    assert [g.goal_id for g in resp.goals_canceling] == [goals[2].goal_id]
    results = [g.result(timeout=10) for g in goals]
    assert [r.status for r in results] == [4, 4, 5, 4]
    assert results[2].result.message == "stopped"
    # get_result after the goal ended answers at once with the same result
    t = time.monotonic()
    again = ActionClient(cli.node, cli.name, cli.action)
    late = again.node.query(
        again.key("get_result"), S.GetResultResponse, S.GetResultRequest(goal_id=goals[0].goal_id)
    )
    assert late.status == 4 and time.monotonic() - t < 1


def test_cancel_all(action_pair: tuple[ActionServer, ActionClient]) -> None:
    srv, cli = action_pair
    goals = [cli.send_goal(_goal(4, startup=True)) for _ in range(3)]
    for _ in goals:
        assert srv.running.acquire(timeout=5)  # type: ignore[attr-defined]
    resp = cli.cancel()
    assert len(resp.goals_canceling) == 3
    assert {g.result(timeout=10).status for g in goals} == {S.STATUS_CANCELED}


@pytest.mark.slow
def test_goal_longer_than_ten_seconds(action_pair: tuple[ActionServer, ActionClient]) -> None:
    """220 steps of 50 ms: 11 s, past Zenoh's default 10 s query timeout; the client's
    get_result queries (4 s each here) are renewed until the held one is answered."""
    _, cli = action_pair
    cli.poll = 4.0
    t = time.monotonic()
    g = cli.send_goal(_goal(1, startup=True))
    res = g.result(timeout=60)
    assert res.status == S.STATUS_SUCCEEDED
    assert time.monotonic() - t > 10.5


def test_duplicate_goal_id_is_refused(action_pair: tuple[ActionServer, ActionClient]) -> None:
    _, cli = action_pair
    g = cli.send_goal(_goal(1))
    with pytest.raises(GoalRejected, match="already in use"):
        cli.send_goal(_goal(1), goal_id=g.goal_id)
    assert g.result(timeout=10).status == 4
