"""The client's health policy against a real gateway process that is killed and
restarted: fail fast, watch ``_gateway/alive``, GatewayLost without a busy retry, come
back and go on (or not, with ``reconnect=False``), goals across a restart, the contract
check, stale state."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import schemas as S
from backends.sim import SimBackend
from gateway.client import (
    ConnectionState,
    ContractMismatch,
    GatewayLost,
    GoalUnknown,
    Robot,
    StaleState,
    connect,
)
from gateway.server import Gateway
from gateway.transport import CODEC, Node

from .conftest import GatewayProcess, free_port, locator, wait_until

MODE = "/supervisor/change_system_mode"


def kill(gp: GatewayProcess) -> None:
    """SIGKILL: the gateway vanishes without a goodbye."""
    os.kill(gp.proc.pid, signal.SIGKILL)
    gp.proc.wait(timeout=10)


@pytest.fixture
def restartable(tmp_path: Path) -> Iterator[list[GatewayProcess]]:
    """``rgw serve`` on a port that a restart reuses; the list holds the current one."""
    gps = [GatewayProcess(free_port(), tmp_path)]
    try:
        gps[0].wait_ready()
        yield gps
    finally:
        for gp in gps:
            gp.stop()


def restart(gps: list[GatewayProcess], tmp_path: Path) -> GatewayProcess:
    gp = GatewayProcess(gps[-1].port, tmp_path)
    gps.append(gp)
    return gp


@pytest.mark.slow
def test_lost_then_back_and_going_on(restartable: list[GatewayProcess], tmp_path: Path) -> None:
    gp = restartable[0]
    with connect(gp.locator) as robot:
        status = robot.subscribe("/supervisor/system_status")
        assert status.wait(5).current_mode.mode == 99
        assert robot.connection_state is ConnectionState.CONNECTED
        kill(gp)
        assert wait_until(lambda: robot.connection_state is ConnectionState.LOST, 5)

        # A goal waited for while the gateway is away: GatewayLost once the caller's
        # timeout runs out, with a back-off (no busy retry: little CPU meanwhile).
        t, cpu = time.monotonic(), time.process_time()
        with pytest.raises(GatewayLost, match=r"1\.5 s"):
            robot.call("/map_manager/get_map_list", timeout=1.5)
        assert 1.4 < time.monotonic() - t < 3.0
        assert time.process_time() - cpu < 0.3
        with pytest.raises(GatewayLost):
            robot.publish("/control/cmd_vel", {})

        restart(restartable, tmp_path)
        assert wait_until(lambda: robot.connection_state is ConnectionState.CONNECTED, 20)
        n = status.count
        assert wait_until(lambda: status.count > n, 5)  # the subscription came back by itself
        res = robot.action(MODE, {"target_mode": {"mode": 4}}, timeout=30)
        assert res.status == S.STATUS_SUCCEEDED
        assert robot.connection.epoch == 1


@pytest.mark.slow
def test_a_goal_across_a_restart_is_unknown(
    restartable: list[GatewayProcess], tmp_path: Path
) -> None:
    gp = restartable[0]
    with connect(gp.locator) as robot:
        started: list[S.ChangeSystemMode_Feedback] = []
        goal = robot.send_goal(MODE, {"target_mode": {"mode": 1}}, on_feedback=started.append)
        assert wait_until(lambda: started, 5)
        kill(gp)
        t, cpu = time.monotonic(), time.process_time()
        with pytest.raises(GatewayLost, match="outcome is unknown"):
            goal.result(timeout=2.0)  # away for the whole timeout
        assert time.monotonic() - t >= 1.9 and time.process_time() - cpu < 0.3
        assert not goal.done()
        restart(restartable, tmp_path)
        with pytest.raises(GoalUnknown) as exc:
            goal.result(timeout=30)
        assert exc.value.code == "unknown_after_restart" and goal.done()


@pytest.mark.slow
def test_reconnect_false_ends_at_once(restartable: list[GatewayProcess]) -> None:
    gp = restartable[0]
    with connect(gp.locator, reconnect=False) as robot:
        started: list[S.ChangeSystemMode_Feedback] = []
        goal = robot.send_goal(MODE, {"target_mode": {"mode": 1}}, on_feedback=started.append)
        assert wait_until(lambda: started, 5)
        kill(gp)
        assert wait_until(lambda: robot.connection_state is ConnectionState.CLOSED, 5)
        t = time.monotonic()
        with pytest.raises(GatewayLost, match="reconnect=False"):
            goal.result(timeout=10)
        with pytest.raises(GatewayLost):
            robot.call("/map_manager/get_map_list", timeout=10)
        assert time.monotonic() - t < 0.5


def test_contract_major_mismatch_is_a_clear_error() -> None:
    port = free_port()
    with Node.open(listen=[locator(port)]) as fake:  # a gateway from the future
        info = S.GatewayInfo(contract_version="2.0", backend="none")
        fake.queryable("_gateway/info", lambda q, _p, fmt: fake.reply(q, info, fmt))
        fake.declare_token("_gateway/alive")
        t = time.monotonic()
        with pytest.raises(ContractMismatch, match=r"contract 2\.0") as exc:
            connect(locator(port), timeout=5)
        assert exc.value.field == "contract_version" and time.monotonic() - t < 3
        minor = S.GatewayInfo(contract_version=f"{S.CONTRACT_VERSION.split('.')[0]}.99")
        with Node.open(listen=[locator(p2 := free_port())]) as newer:
            newer.queryable("_gateway/info", lambda q, _p, fmt: newer.reply(q, minor, fmt))
            with connect(locator(p2), timeout=5) as robot:  # a newer minor only adds fields
                assert robot.info.contract_version.endswith(".99")
    assert CODEC  # (the codec the fake replies with is the real one)


@pytest.mark.slow
def test_state_older_than_the_bound_is_refused(tmp_path: Path) -> None:
    port = free_port()
    gw = Gateway(SimBackend(speed=1.0), listen=[locator(port)], state_dir=tmp_path)
    robot: Robot | None = None
    try:
        robot = connect(locator(port), max_state_age=0.3, timeout=20)
        assert robot.state.age < 0.3
        assert robot.left_arm.q.shape == (7,)
        gw.close()  # no more state
        assert wait_until(lambda: robot is not None and _stale(robot), 5)
        with pytest.raises(StaleState, match=r"over the 0\.3 s bound"):
            _ = robot.left_arm.pose
    finally:
        gw.close()
        if robot is not None:
            robot.close()


def _stale(robot: Robot) -> bool:
    try:
        _ = robot.state
    except StaleState:
        return True
    return False
