"""The client SDK against a gateway: connect, subscribe, publish, call, actions, asyncio."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

import schemas as S
from backends import NullBackend
from gateway.client import (
    EndpointUnavailable,
    GatewayError,
    GatewayNotFound,
    GoalRejected,
    Robot,
    ServiceError,
    connect,
    connect_async,
)
from gateway.server import Gateway

from .conftest import free_port, locator, wait_until


def test_a_refused_connection_fails_fast() -> None:
    t = time.monotonic()
    with pytest.raises(GatewayNotFound, match="cannot reach") as exc:
        connect(locator(free_port()), timeout=10.0)
    assert time.monotonic() - t < 1.0
    assert exc.value.code == "not_found" and isinstance(exc.value, ConnectionError)


def test_info(robot: Robot) -> None:
    info = robot.info
    assert info.backend == "none" and info.clock == "wall" and info.names == "sim"
    served = {e.name for e in info.endpoints}
    assert "/control/move_robot_sim" in served and "/control/move_robot" not in served
    sup = next(e for e in info.endpoints if e.name == "/supervisor/change_system_mode")
    assert sup.available and sup.key == "supervisor/change_system_mode"
    assert not next(e for e in info.endpoints if e.name == "/feedback/joint_sim").available


def test_names_resolve_to_what_the_gateway_serves(robot: Robot) -> None:
    assert robot.resolve("/feedback/joint")[0] == "/feedback/joint_sim"
    assert robot.resolve("/feedback/joint_sim")[0] == "/feedback/joint_sim"
    assert robot.resolve("/feedback/odom")[0] == "/feedback/odom"
    with pytest.raises(KeyError, match="not an endpoint"):
        robot.resolve("/feedback/nothing")


@pytest.mark.slow
def test_status_topic_and_mode_switch(robot: Robot) -> None:
    status = robot.subscribe("/supervisor/system_status")
    first = status.wait(timeout=5)
    assert first.current_mode == S.SystemMode.of(99)
    fb: list[S.ChangeSystemMode_Feedback] = []
    res = robot.action(
        "/supervisor/change_system_mode",
        {"target_mode": {"mode": 3, "mode_name": "MAPPING"}},
        on_feedback=fb.append,
        timeout=30,
    )
    assert res.status == S.STATUS_SUCCEEDED and res.result.success
    assert status.wait(timeout=5, where=lambda s: s.current_mode.mode == 3).startup_mode.mode == 99
    assert wait_until(lambda: fb and fb[-1].progress == 100.0)
    assert [f.status for f in fb][:1] == ["switching to MAPPING"]  # no node host: nothing runs


def test_bad_input_is_refused_before_sending(robot: Robot) -> None:
    with pytest.raises(ValueError, match=r"linear\.x"):
        robot.publish("/control/cmd_vel", {"linear": {"x": 3}})
    with pytest.raises(ValueError, match="map_name"):
        robot.call("/mapping_node/set_map_name", {"map_name": "a b"})
    with pytest.raises(ValueError, match="not a service"):
        robot.call("/feedback/odom")
    with pytest.raises(GoalRejected, match="not available on the 'none' backend"):
        robot.send_goal("/control/move_robot", {"type": "StopMove", "motion_group": "WholeBody"})
    with pytest.raises(GatewayError) as exc:  # one tree: the root catches every refusal
        robot.send_goal("/control/move_robot", {"type": "StopMove", "motion_group": "WholeBody"})
    assert isinstance(exc.value, GoalRejected) and exc.value.code == "unavailable"  # contract 1.2
    with pytest.raises(EndpointUnavailable, match="not served"):
        robot.left_hand.close()  # the typed parts check _gateway/info first


def test_unavailable_service_and_command_event(robot: Robot) -> None:
    with pytest.raises(ServiceError) as exc:
        robot.call("/map_manager/get_map_list")
    assert exc.value.code == "unavailable"
    events = robot.events()
    assert wait_until(
        lambda: (
            (
                robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.2]}),
                events.latest(),
            )[-1]
            is not None
        )
    )
    ev = events.latest()
    assert ev.source == "/control/joint_position_sim" and ev.code == "unavailable"


@pytest.mark.slow
def test_two_gateways_in_namespaces_do_not_see_each_other(tmp_path: Path) -> None:
    pa, pb = free_port(), free_port()
    a = Gateway(NullBackend(), namespace="r1", listen=[locator(pa)], state_dir=tmp_path / "a")
    b = Gateway(
        NullBackend(),
        namespace="r2",
        listen=[locator(pb)],
        connect=[locator(pa)],
        state_dir=tmp_path / "b",
    )
    try:
        with connect(locator(pa), namespace="r1") as r1, connect(locator(pa), namespace="r2") as r2:
            assert r1.info.namespace == "r1" and r2.info.namespace == "r2"
            assert (
                next(e.key for e in r2.info.endpoints if e.plain_name == "/feedback/odom")
                == "r2/feedback/odom"
            )
            ev1, ev2 = r1.events(), r2.events()
            st1 = r1.subscribe("/supervisor/system_status")
            st2 = r2.subscribe("/supervisor/system_status")
            res = r1.action(
                "/supervisor/change_system_mode", {"target_mode": {"mode": 1}}, timeout=30
            )
            assert res.status == S.STATUS_SUCCEEDED
            assert st1.wait(timeout=5, where=lambda s: s.current_mode.mode == 1)
            assert st2.wait(timeout=5).current_mode.mode == 99
            assert wait_until(lambda: (r1.publish("/control/cmd_vel", {}), ev1.count)[-1] > 0)
            assert ev1.latest().source == "/control/cmd_vel"
            time.sleep(0.3)  # a negative check needs a window: r2 must stay silent in it
            assert ev2.count == 0
    finally:
        b.close()
        a.close()


@pytest.mark.slow
def test_asyncio_client(gateway: Gateway, port: int) -> None:
    async def main() -> tuple[int, int, str]:
        robot = await connect_async(locator(port))
        async with robot:
            stream = robot.stream("/supervisor/system_status")
            first = await asyncio.wait_for(anext(stream), 5)
            res = await robot.action(
                "/supervisor/change_system_mode", {"target_mode": {"mode": 4}}, timeout=30
            )
            await stream.aclose()
            try:
                await robot.call("/map_manager/get_map_name")
            except ServiceError as e:
                code = e.code
            return first.current_mode.mode, res.status, code

    assert asyncio.run(main()) == (99, S.STATUS_SUCCEEDED, "unavailable")
