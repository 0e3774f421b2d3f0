"""The stand-in robot of the ROS 2 backend's tests: ``rgw sim --names plain`` and
``rgw ros2-bridge`` on a ROS domain of the test run's own (the robot's graph), and the
front gateway ``rgw serve --backend ros2`` on the same domain, on another Zenoh port.
Each process is ended by its pid."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from .conftest import ROOT, GatewayProcess, free_port

#: A killed node leaves the graph when its DDS lease runs out (see the profile).
SHORT_LEASE = ROOT / "examples" / "ros2" / "fastdds_short_lease.xml"


def ros_env(domain: int) -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONUNBUFFERED": "1",
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(SHORT_LEASE),
    }


class Proc:
    """One ``rgw`` subprocess with its log, on the ROS domain ``domain``."""

    def __init__(self, args: list[str], log: Path, domain: int) -> None:
        self.log_path = log
        self._log = log.open("a")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cli.main", *args],
            cwd=ROOT,
            env=ros_env(domain),
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def wait_log(self, text: str, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.log_path.read_text():
            assert self.proc.poll() is None, self.log_path.read_text()
            assert time.monotonic() < deadline, self.log_path.read_text()
            time.sleep(0.05)

    def kill(self) -> None:
        """SIGKILL: no goodbye on the graph."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self._log.close()

    def stop(self) -> str:
        if self._log.closed:
            return self.log_path.read_text()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.log_path.read_text()


class StandIn:
    """The simulated robot on ROS 2 and the gateway in front of it."""

    def __init__(self, folder: Path, domain: int, *sim_args: str) -> None:
        self.folder, self.domain = folder, domain
        for sub in ("sim", "front"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        old = os.environ.get("ROS_DOMAIN_ID")
        os.environ["ROS_DOMAIN_ID"] = str(domain)  # GatewayProcess takes os.environ
        try:
            self.sim = GatewayProcess(
                free_port(), folder / "sim", "--names", "plain", *sim_args, command="sim"
            )
        finally:
            if old is None:
                os.environ.pop("ROS_DOMAIN_ID")
            else:
                os.environ["ROS_DOMAIN_ID"] = old
        self.bridge: Proc | None = None
        self.front: Proc | None = None
        self.front_port = free_port()
        self.front_locator = f"tcp/127.0.0.1:{self.front_port}"

    def start_bridge(self) -> Proc:
        self.bridge = Proc(
            ["ros2-bridge", "--connect", self.sim.locator], self.folder / "bridge.log", self.domain
        )
        return self.bridge

    def start(self) -> None:
        self.sim.wait_ready(timeout=120)
        self.start_bridge().wait_log("endpoints bridged")
        self.front = Proc(
            [
                "serve",
                "--backend",
                "ros2",
                "--listen",
                self.front_locator,
                "--state-dir",
                str(self.folder / "front"),
            ],
            self.folder / "front.log",
            self.domain,
        )
        self.front.wait_log("robot-gateway: backend ros2")

    def stop(self) -> dict[str, str]:
        logs = {}
        for name, p in (("front", self.front), ("bridge", self.bridge)):
            if p is not None:
                logs[name] = p.stop()
        logs["sim"] = self.sim.stop()
        return logs
