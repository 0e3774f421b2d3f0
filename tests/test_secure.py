"""examples/secure/: TLS, user/password and roles through Zenoh's access control.

One ``rgw sim`` with the generated ``gateway.json5``; clients are plain Zenoh sessions
with the generated role files, so what is checked is what Zenoh lets through.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

from .certs import make_certs
from .conftest import ROOT, example, free_port, wait_until

write = example("examples/secure/make_config.py").write

JSON = zenoh.Encoding("application/json")
FAKE = 12.345  # a joint position no real sample has


class Secure:
    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.port = free_port()
        make_certs(folder / "certs")
        self.users = write(folder, self.port, "", folder / "certs")
        self.endpoint = f"tls/127.0.0.1:{self.port}"

    def session(self, role: str) -> zenoh.Session:
        name = "helper" if role == "gateway" else role
        return zenoh.open(zenoh.Config.from_file(str(self.folder / f"{name}.json5")))

    def anonymous(self, password: str | None = None) -> zenoh.Config:
        c = zenoh.Config()
        c.insert_json5("mode", '"client"')
        c.insert_json5("connect/endpoints", json.dumps([self.endpoint]))
        c.insert_json5(
            "transport/link/tls/root_ca_certificate",
            json.dumps(str(self.folder / "certs" / "ca.pem")),
        )
        if password is not None:
            c.insert_json5(
                "transport/auth/usrpwd", json.dumps({"user": "operator", "password": password})
            )
        return c


@pytest.fixture(scope="module")
def secure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Secure]:
    folder = tmp_path_factory.mktemp("secure")
    s = Secure(folder)
    log = (folder / "gateway.log").open("w")
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cli.main",
            "sim",
            "--zenoh-config",
            str(folder / "gateway.json5"),
            "--state-dir",
            str(folder / "state"),
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        assert wait_until(lambda: _answers(s), 60, 0.2), (folder / "gateway.log").read_text()
        yield s
    finally:
        p.terminate()
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        log.close()


def _answers(s: Secure) -> bool:
    """Whether the gateway is up and answers a viewer (a session fails until it listens)."""
    try:
        with s.session("viewer") as v:
            return _info(v) is not None
    except zenoh.ZError:
        return False


def _info(s: zenoh.Session) -> Any:
    for r in s.get("_gateway/info?encoding=json", timeout=2.0):
        if r.ok is not None:
            return json.loads(r.ok.payload.to_bytes())
    return None


def _joints(s: zenoh.Session, timeout: float = 10.0) -> list[list[float]]:
    """Joint positions seen on /feedback/joint_sim for a moment."""
    seen: list[list[float]] = []

    def on(sample: zenoh.Sample) -> None:
        seen.append(msgspec.msgpack.decode(sample.payload.to_bytes())["position"])

    sub = s.declare_subscriber("feedback/joint_sim", on)
    try:
        wait_until(lambda: len(seen) >= 20, timeout)
    finally:
        sub.undeclare()
    return seen


def _goal(s: zenoh.Session, target: list[float], goal_id: str = "") -> tuple[list[Any], float]:
    goal = {"type": "MoveJoint", "motion_group": "Torso", "target": target}
    req = {"goal_id": goal_id or uuid.uuid4().hex, "goal": goal}
    t0 = time.monotonic()
    replies = list(
        s.get(
            "control/move_robot_sim/_action/send_goal",
            payload=msgspec.msgpack.encode(req),
            encoding=zenoh.Encoding("application/msgpack"),
            timeout=5.0,
        )
    )
    return [r for r in replies if r.ok is not None], time.monotonic() - t0


def test_a_client_without_valid_credentials_is_refused(secure: Secure) -> None:
    for conf in (secure.anonymous(), secure.anonymous("not the password")):
        with pytest.raises(zenoh.ZError):
            zenoh.open(conf).close()
    # Plain TCP on the same port does not get a session either: the listener is TLS only.
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{secure.port}"]))
    with pytest.raises(zenoh.ZError):
        zenoh.open(c).close()


def test_a_viewer_reads_but_cannot_move_the_robot(secure: Secure) -> None:
    with secure.session("viewer") as v:
        info = _info(v)
        assert info is not None and info["backend"] == "mujoco"
        before = _joints(v)
        assert len(before) >= 20, "a viewer receives joint feedback"
        replies, dt = _goal(v, [0.1, 0.1, 0.0])
        # Access control stops the query at the gateway: no reply, and at once (the
        # viewer learns there is no route for it, not after a timeout).
        assert replies == [] and dt < 2.0, (replies, dt)
        v.put(
            "control/joint_position_sim",
            json.dumps({"name": ["WAIST"], "position": [0.3]}),
            encoding=JSON,
        )
        time.sleep(1.0)
        after = _joints(v)
        assert abs(after[-1][3] - before[-1][3]) < 1e-3, "nothing moved"
        # A read-only service answers.
        r = list(v.get("map_manager/get_map_list?encoding=json", timeout=5.0))
        assert (r and r[0].ok is not None) or r[0].err is not None


def test_an_operator_moves_the_robot_and_nobody_but_the_gateway_publishes_state(
    secure: Secure,
) -> None:
    with secure.session("viewer") as v, secure.session("operator") as op:
        fake_seen = threading.Event()

        def on(sample: zenoh.Sample) -> None:
            try:
                msg = msgspec.msgpack.decode(sample.payload.to_bytes())
            except msgspec.DecodeError:
                return
            if FAKE in msg.get("position", []):
                fake_seen.set()

        before = _joints(v)[-1]
        sub = v.declare_subscriber("feedback/joint_sim", on)
        goal_id = uuid.uuid4().hex
        replies, _ = _goal(op, [0.05, 0.05, 0.0], goal_id)
        assert replies, "the operator's goal is answered"
        assert msgspec.msgpack.decode(replies[0].ok.payload.to_bytes())["accepted"] is True
        spoof = msgspec.msgpack.encode({"name": ["WAIST"], "position": [FAKE]})
        enc = zenoh.Encoding("application/msgpack")
        for _ in range(20):
            op.put("feedback/joint_sim", spoof, encoding=enc)
            time.sleep(0.02)
        assert not fake_seen.wait(1.0), "an operator cannot publish the robot's state"
        result = [
            msgspec.msgpack.decode(r.ok.payload.to_bytes())
            for r in op.get(
                "control/move_robot_sim/_action/get_result",
                payload=msgspec.msgpack.encode({"goal_id": goal_id}),
                encoding=enc,
                timeout=60.0,
            )
            if r.ok is not None
        ]
        assert result and result[0]["status"] == 4, result
        after = _joints(v)[-1]
        assert max(abs(a - b) for a, b in zip(after[:3], before[:3], strict=True)) > 0.02
        # The gateway's own user (its helper processes) may.
        with secure.session("gateway") as helper:
            for _ in range(20):
                helper.put("feedback/joint_sim", spoof, encoding=enc)
                time.sleep(0.02)
            assert fake_seen.wait(3.0), "the rule is what stops a spoofer, not a broken path"
        sub.undeclare()


def test_camera_frames_come_through_the_tls_gateway(secure: Secure) -> None:
    """The cameras' renderer joins the TLS-only gateway with the gateway's configuration
    (TLS, and the gateway's own user, whose role may publish the robot's topics): a
    viewer receives a camera frame, and the gateway said at start how images travel."""
    got: list[tuple[bool, bytes]] = []

    def on(sample: zenoh.Sample) -> None:
        got.append((sample.payload.as_shm() is not None, sample.payload.to_bytes()))

    log = secure.folder / "gateway.log"
    with secure.session("viewer") as v:
        sub = v.declare_subscriber("orbbec/rear/rgb", on)
        try:
            assert wait_until(lambda: got, 60, 0.05), log.read_text()[-3000:]
        finally:
            sub.undeclare()
    img = msgspec.msgpack.decode(got[0][1])
    assert (img["width"], img["height"], img["encoding"]) == (640, 480, "rgb8")
    assert len(img["data"]) == 640 * 480 * 3 and img["header"]["frame_id"]
    assert "robot-gateway: cameras: renderer ready" in log.read_text()


def _lost_events(s: zenoh.Session, token_key: str, timeout: float) -> list[dict[str, Any]]:
    """Declare ``token_key`` as a liveliness token from ``s``, drop it, and collect the
    ``client_lost`` events naming it for ``timeout`` s."""
    got: list[dict[str, Any]] = []

    def on(sample: zenoh.Sample) -> None:
        ev = msgspec.msgpack.decode(sample.payload.to_bytes())
        if ev["code"] == "client_lost" and ev["source"] == token_key:
            got.append(ev)

    sub = s.declare_subscriber("_gateway/events", on)
    try:
        token = s.liveliness().declare_token(token_key)
        time.sleep(0.5)  # the token's declaration reaches the gateway's watcher
        token.undeclare()
        wait_until(lambda: bool(got), timeout)
    finally:
        sub.undeclare()
    return got


def test_only_an_operator_may_declare_the_dead_man_token(secure: Secure) -> None:
    """A dead-man token stops the whole robot, others' goals included (docs/wire.md):
    a viewer's is dropped by access control, an operator's holds the robot."""
    with secure.session("viewer") as v:
        assert not _lost_events(v, "_client/viewer1/stop_on_loss", 3.0)
    with secure.session("operator") as o:
        assert _lost_events(o, "_client/operator1/stop_on_loss", 10.0)
