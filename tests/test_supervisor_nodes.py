"""The supervisor runs the modes' nodes (ruling 11): start-up, real stops and starts in
the feedback, a switch refused while a node cannot stop, a canceled switch put back."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from backends import NullBackend
from gateway.client import connect
from gateway.server import Gateway
from gateway.supervisor import Supervisor

from .conftest import free_port, locator, wait_until


class Host:
    """A node host that records what the supervisor asks of it."""

    def __init__(self) -> None:
        self.running: set[str] = set()
        self.log: list[str] = []
        self.saving = False
        self.lock = threading.Lock()

    def hosts(self, node: str) -> bool:
        return node in ("mapping_node", "localization_node")

    def start_node(self, node: str, mode: str) -> str:
        with self.lock:
            self.running.add(node)
            self.log.append(f"start {node}")
        return f"started {node}"

    def stop_node(self, node: str, mode: str) -> str:
        with self.lock:
            self.running.discard(node)
            self.log.append(f"stop {node}")
        return f"stopped {node}"

    def busy(self, node: str) -> str | None:
        return (
            "mapping_node is saving the map 'lab'"
            if self.saving and node == "mapping_node"
            else None
        )


@pytest.mark.slow
def test_modes_start_and_stop_their_nodes(tmp_path: Path) -> None:
    (tmp_path / "supervisor.json").write_text('{"startup_mode": 1}')
    host = Host()
    port = free_port()
    sup = Supervisor(state_file=tmp_path / "supervisor.json", step_s=0.05, nodes=host)
    gw = Gateway(NullBackend(), listen=[locator(port)], providers=[sup])
    try:
        assert wait_until(lambda: host.running == {"localization_node"})  # start-up mode
        with connect(locator(port), timeout=20) as robot:
            fb: list[str] = []
            res = robot.action(
                "/supervisor/change_system_mode",
                {"target_mode": {"mode": 3}},
                on_feedback=lambda f: fb.append(f.status),
                timeout=30,
            )
            assert res.result.success
            # the last feedback may come just after the result (its own channel)
            assert wait_until(lambda: len(fb) >= 4, 5), fb
            assert fb[:4] == [
                "stopping localization_node",
                "stopped localization_node",
                "starting mapping_node",
                "started mapping_node",
            ]
            assert "stopped localization_node; started mapping_node" in res.result.message
            assert host.running == {"mapping_node"}
            # in the middle of a save: refused with the reason, nothing changes
            host.saving = True
            host.log.clear()
            res = robot.action(
                "/supervisor/change_system_mode", {"target_mode": {"mode": 1}}, timeout=30
            )
            assert not res.result.success and "saving the map 'lab'" in res.result.message
            assert host.log == [] and host.running == {"mapping_node"}
            st = robot.next("/supervisor/system_status", timeout=5)
            assert st.current_mode.mode_name == "MAPPING"
            host.saving = False
            # TELEOPERATION and ACT run localization only; between them nothing restarts
            robot.action("/supervisor/change_system_mode", {"target_mode": {"mode": 2}}, timeout=30)
            host.log.clear()
            res = robot.action(
                "/supervisor/change_system_mode", {"target_mode": {"mode": 4}}, timeout=30
            )
            assert res.result.success and host.log == []
    finally:
        gw.close()


@pytest.mark.slow
def test_a_canceled_switch_puts_the_nodes_back(tmp_path: Path) -> None:
    host = Host()
    port = free_port()
    sup = Supervisor(state_file=tmp_path / "supervisor.json", step_s=1.0, nodes=host)
    gw = Gateway(NullBackend(), listen=[locator(port)], providers=[sup])
    try:
        with connect(locator(port), timeout=20) as robot:
            robot.action("/supervisor/change_system_mode", {"target_mode": {"mode": 3}}, timeout=30)
            assert host.running == {"mapping_node"}
            g = robot.send_goal("/supervisor/change_system_mode", {"target_mode": {"mode": 1}})
            assert wait_until(lambda: "stop mapping_node" in host.log, timeout=10)
            g.cancel()
            res = g.result(30)
            assert not res.result.success and "still in MAPPING" in res.result.message
            assert host.running == {"mapping_node"}
    finally:
        gw.close()
