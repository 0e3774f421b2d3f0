"""Fleets: three ``rgw serve --backend pinocchio`` in namespaces r1-r3 behind an
``rgw router`` with examples/fleet's configuration (accounts, access control), found
with ``rgw fleet`` and ``discover``, commanded through a second, linked router, and
refused where the operator's account does not reach.

Every process is real (routers, gateways, the CLI) and every session a real Zenoh one.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
import pytest
import zenoh

from gateway.client import ConnectionState, GatewayError, GatewayLost, connect, discover
from schemas import GatewayInfo

from .conftest import ROOT, example, free_port, wait_until

write = example("examples/fleet/make_config.py").write

ROBOTS = ("r1", "r2", "r3")
pytestmark = pytest.mark.slow


class Proc:
    """An ``rgw`` command in a subprocess, its output in a log file, ended by its pid."""

    def __init__(self, folder: Path, name: str, *args: str) -> None:
        self.log_path = folder / f"{name}.log"
        self._log = self.log_path.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cli.main", *args],
            cwd=ROOT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()

    def log(self) -> str:
        return self.log_path.read_text()


class FleetSite:
    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.port, self.port_b = free_port(), free_port()
        self.router = f"tcp/127.0.0.1:{self.port}"
        self.router_b = f"tcp/127.0.0.1:{self.port_b}"
        write(folder, self.port, self.port_b, list(ROBOTS))
        self.procs: dict[str, Proc] = {}

    def config(self, account: str) -> str:
        return str(self.folder / f"{account}.json5")

    def start(self, name: str, *args: str) -> Proc:
        p = self.procs[name] = Proc(self.folder, name, *args)
        return p

    def logs(self) -> str:
        return "\n".join(f"--- {n}\n{p.log()[-2000:]}" for n, p in self.procs.items())


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FleetSite]:
    s = FleetSite(tmp_path_factory.mktemp("fleet"))
    try:
        s.start("router", "router", "--zenoh-config", s.config("router"))
        for ns in ROBOTS:
            s.start(
                ns,
                "serve",
                "--backend",
                "pinocchio",
                "--namespace",
                ns,
                "--zenoh-config",
                s.config("robot"),
                "--state-dir",
                str(s.folder / ns),
            )
        # a cold start of three gateways on a loaded 2-core machine: a generous bound
        assert wait_until(lambda: _listed(s) == set(ROBOTS), 120, 0.5), s.logs()
        yield s
    finally:
        for p in reversed(list(s.procs.values())):
            p.stop()


def _listed(s: FleetSite) -> set[str]:
    try:
        return {r.namespace for r in discover(s.router, 2.0, config_file=s.config("fleet"))}
    except GatewayError:
        return set()  # the router is not listening yet


def _rgw(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_rgw_fleet_lists_every_robot_with_its_namespace_and_backend(site: FleetSite) -> None:
    t0 = time.monotonic()
    out = _rgw("fleet", "-e", site.router, "--zenoh-config", site.config("fleet"), "--json")
    print(f"rgw fleet --json: {time.monotonic() - t0:.2f} s, the interpreter's start included")
    assert out.returncode == 0, out.stderr
    robots = json.loads(out.stdout)
    assert [r["namespace"] for r in robots] == list(ROBOTS)
    for r in robots:
        assert r["backend"] == "pinocchio"
        assert r["end_effectors"] == "left=hand,right=hand"
        assert r["robot_status"] and r["system_mode"], r  # from the gateway's own topics
        assert r["locators"] == []  # robot.json5: it connects out and listens nowhere
    # the table names them too
    table = _rgw("fleet", "-e", site.router, "--zenoh-config", site.config("fleet"))
    assert table.returncode == 0, table.stderr
    for ns in ROBOTS:
        assert ns in table.stdout
    assert "3 robots" in table.stdout


def test_one_info_reply_per_robot_each_on_its_own_namespace(site: FleetSite) -> None:
    with zenoh.open(zenoh.Config.from_file(site.config("fleet"))) as s:
        replies = list(
            s.get(
                "**/_gateway/info?encoding=json",
                timeout=5.0,
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
            )
        )
    keys = sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)
    assert keys == [f"{ns}/_gateway/info" for ns in ROBOTS]
    for r in replies:
        assert r.ok is not None
        info = msgspec.json.decode(r.ok.payload.to_bytes(), type=GatewayInfo)
        assert str(r.ok.key_expr) == f"{info.namespace}/_gateway/info"


def test_rgw_fleet_without_a_router_says_so(site: FleetSite) -> None:
    out = _rgw("fleet", "-e", f"tcp/127.0.0.1:{free_port()}", "--json")
    assert out.returncode == 6, (out.stdout, out.stderr)
    assert "nothing listens" in out.stderr


def test_rgw_fleet_with_no_robot_behind_the_router_exits_6(tmp_path: Path) -> None:
    router = f"tcp/127.0.0.1:{free_port()}"
    p = Proc(tmp_path, "empty", "router", "--listen", router)
    try:
        assert wait_until(lambda: "listening on" in p.log(), 60, 0.1), p.log()
        out = _rgw("fleet", "-e", router, "--json", "--timeout", "1")
        assert out.returncode == 6, (out.stdout, out.stderr)
        assert json.loads(out.stdout) == []
        assert "no robot answered" in out.stderr
    finally:
        p.stop()


def _joint_samples(robot: Any, seconds_of_robot_time: float) -> list[Any]:
    """Joint feedback received until it spans ``seconds_of_robot_time`` of the robot's
    clock (the stamps), so a loaded machine stretches the wait, not the measure."""
    got: list[Any] = []
    with robot.subscribe("/feedback/joint", keep=100_000) as sub:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            m = sub.recv(timeout=5)
            got.append(m)
            if _span(got) >= seconds_of_robot_time:
                break
    return got


def _span(msgs: list[Any]) -> float:
    if len(msgs) < 2:
        return 0.0
    a, b = msgs[0].header.stamp, msgs[-1].header.stamp
    return (b.sec - a.sec) + (b.nanosec - a.nanosec) * 1e-9


def test_a_client_on_router_b_commands_a_robot_on_router_a(site: FleetSite) -> None:
    b = site.start("router_b", "router", "--zenoh-config", site.config("router_b"))
    try:
        # the fleet account, on router B (the locator given wins over the file's)
        assert wait_until(lambda: _listed_b(site) == set(ROBOTS), 60, 0.5), site.logs()
        fleet = site.config("fleet")
        with connect(site.router_b, namespace="r3", timeout=20, config_file=fleet) as robot:
            rate = next(e.rate for e in robot.info.endpoints if e.plain_name == "/feedback/joint")
            assert rate > 0
            msgs = _joint_samples(robot, 2.0)
            # two seconds of the robot's time came through both routers at the robot's
            # rate (the stamps' spacing); a link of a loaded machine drops state-class
            # samples rather than delay them (docs/wire.md): 179 of 200 Hz came in a
            # suite run at load 14-19, 196-200 on a quieter one (docs/performance.md)
            received = (len(msgs) - 1) / _span(msgs)
            gaps = np.diff([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
            assert abs(float(np.median(gaps)) - 1.0 / rate) < 1e-4, np.median(gaps)
            assert received >= 0.75 * rate, (received, rate)
            start = robot.torso.q
            target = start + np.array([0.0, 0.05, -0.05])
            result = robot.torso.move_joint(target).result(timeout=60)
            assert result.success, result
            assert wait_until(lambda: np.allclose(robot.torso.q, target, atol=2e-3), 10)
            print(f"feedback through two routers: {received:.1f} Hz of {rate:g} Hz")
    finally:
        b.stop()


def _listed_b(s: FleetSite) -> set[str]:
    try:
        return {r.namespace for r in discover(s.router_b, 2.0, config_file=s.config("fleet"))}
    except GatewayError:
        return set()


def test_the_operator_of_r1_commands_r1_and_is_refused_on_r2(site: FleetSite) -> None:
    op = site.config("operator_r1")
    # the operator sees the whole fleet
    assert {r.namespace for r in discover(site.router, 5.0, config_file=op)} == set(ROBOTS)
    with connect(site.router, namespace="r2", timeout=20, config_file=site.config("fleet")) as w:
        before, waist = w.torso.q, w.waist.q
        with connect(site.router, namespace="r2", timeout=20, config_file=op) as r2:
            with pytest.raises(GatewayError) as refused:
                r2.torso.move_joint(before + np.array([0.0, 0.05, -0.05])).result(timeout=10)
            r2.publish(
                "/control/joint_position", {"name": ["WAIST"], "position": [float(waist[0]) + 0.2]}
            )
        print(f"r1's operator on r2: {type(refused.value).__name__}: {refused.value}")
        time.sleep(1.0)  # what a dropped command would have moved by now
        assert np.allclose(w.torso.q, before, atol=1e-3), "r2 did not move"
        assert np.allclose(w.waist.q, waist, atol=1e-3), "r2's waist did not move"
    goal = "{type: MoveJoint, motion_group: Torso, target: [0, 0.05, -0.05]}"
    cli = _rgw("action", "/control/move_robot_sim", goal, "-n", "r2", "-e", site.router,
               "--zenoh-config", op, "--timeout", "3")  # fmt: skip
    assert cli.returncode == 7, (cli.stdout, cli.stderr)  # no reply: exit 7, timeout
    with connect(site.router, namespace="r1", timeout=20, config_file=op) as r1:
        start = r1.torso.q
        target = start + np.array([0.0, 0.05, -0.05])
        assert r1.torso.move_joint(target).result(timeout=60).success
        assert wait_until(lambda: np.allclose(r1.torso.q, target, atol=2e-3), 10)


def test_the_example_moves_each_robots_torso_in_turn(site: FleetSite) -> None:
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "fleet" / "torso_each.py"),
            site.router,
            "--zenoh-config",
            site.config("fleet"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, (out.stdout, out.stderr)
    lines = out.stdout.splitlines()
    assert lines[0] == "3 robots: r1, r2, r3"
    moved = [ln.split(":")[0] for ln in lines if "success=True" in ln]
    back = [ln.split(":")[0] for ln in lines if ln.endswith("torso back")]
    assert moved == back == list(ROBOTS), out.stdout


def test_rgw_fleet_watch_sees_a_killed_robot_leave(site: FleetSite) -> None:
    """Last in the module: it kills r3."""
    watch = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "fleet",
            "--watch",
            "--json",
            "-e",
            site.router,
            "--zenoh-config",
            site.config("fleet"),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[dict[str, Any]] = []
    reader = threading.Thread(target=_read, args=(watch.stdout, lines), daemon=True)
    reader.start()
    try:
        joined = lambda: {e["namespace"] for e in lines if e["event"] == "joined"}  # noqa: E731
        assert wait_until(lambda: joined() == set(ROBOTS), 60, 0.1), lines
        assert all(e["backend"] == "pinocchio" for e in lines)
        r3 = connect(site.router, namespace="r3", config_file=site.config("fleet"),
                     reconnect=False, timeout=20)  # fmt: skip
        site.procs["r3"].proc.send_signal(signal.SIGKILL)
        killed = time.time()
        left = lambda: [e for e in lines if e["event"] == "left"]  # noqa: E731
        assert wait_until(left, 30, 0.05), lines
        assert [e["namespace"] for e in left()] == ["r3"]
        print(f"r3 SIGKILLed: left {left()[0]['at'] - killed:.3f} s later")
        try:  # its handles say so, as for any gateway that goes away
            assert wait_until(lambda: r3.connection_state is ConnectionState.CLOSED, 30)
            with pytest.raises(GatewayLost):
                r3.call("/control/set_property", {"property_type": "SpeedRatio", "value": "1.0"})
        finally:
            r3.close()
        out = _rgw("fleet", "-e", site.router, "--zenoh-config", site.config("fleet"), "--json")
        assert [r["namespace"] for r in json.loads(out.stdout)] == ["r1", "r2"]
    finally:
        watch.send_signal(signal.SIGINT)
        try:
            watch.wait(timeout=30)
        except subprocess.TimeoutExpired:
            watch.kill()
            watch.wait()
        for f in (watch.stdout, watch.stderr):
            if f is not None:
                f.close()


def _read(stream: IO[str] | None, into: list[dict[str, Any]]) -> None:
    assert stream is not None
    for line in stream:
        into.append(json.loads(line))


def test_make_config_writes_the_fleet_files(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "fleet" / "make_config.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    names = ["router", "router_b", "robot", "fleet", "operator_r1", "operator_r2", "operator_r3"]
    for name in names:
        f = tmp_path / f"{name}.json5"
        assert f.stat().st_mode & 0o777 == 0o600, f  # each holds a password
        zenoh.Config.from_file(str(f))  # Zenoh reads it
    users = (tmp_path / "users.txt").read_text().splitlines()
    assert sorted(u.split(":")[0] for u in users) == sorted(
        ["router", "robot", "fleet", "operator_r1", "operator_r2", "operator_r3"]
    )


def _client(locator: str) -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([locator]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def test_rgw_router_access_control_flag(tmp_path: Path) -> None:
    """--access-control FILE: Zenoh's rules from a file of their own (here by interface,
    so no accounts are needed): a put on blocked/** never reaches the subscriber."""
    acl = tmp_path / "acl.json5"
    acl.write_text(
        json.dumps(
            {
                "default_permission": "allow",
                "rules": [
                    {
                        "id": "no_blocked",
                        "permission": "deny",
                        "flows": ["ingress"],
                        "messages": ["put"],
                        "key_exprs": ["blocked/**"],
                    }
                ],
                "subjects": [{"id": "loopback", "interfaces": ["lo"]}],
                "policies": [{"rules": ["no_blocked"], "subjects": ["loopback"]}],
            }
        )
    )
    bad = _rgw("router", "--access-control", str(tmp_path / "missing.json5"))
    assert bad.returncode == 2 and "missing.json5" in bad.stderr, bad.stderr
    router = f"tcp/127.0.0.1:{free_port()}"
    p = Proc(tmp_path, "acl", "router", "--listen", router, "--access-control", str(acl))
    try:
        assert wait_until(lambda: "access control on" in p.log(), 60, 0.1), p.log()
        got: list[str] = []
        with _client(router) as sub_s, _client(router) as pub_s:
            sub = sub_s.declare_subscriber("**", lambda s: got.append(str(s.key_expr)))
            time.sleep(0.5)  # the subscriber's declaration reaches the router
            for _ in range(5):
                pub_s.put("blocked/x", b"1")
                pub_s.put("open/x", b"1")
                time.sleep(0.05)
            assert wait_until(lambda: len(got) >= 5, 10), got
            time.sleep(0.3)
            sub.undeclare()
        assert set(got) == {"open/x"}, got
    finally:
        p.stop()
