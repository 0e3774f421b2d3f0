"""``--zenoh-config``: what the file says wins unless a flag says otherwise."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import psutil
import pytest
import zenoh

from gateway.transport.config import listen_endpoints, make_config

from .certs import make_certs
from .conftest import ROOT, free_port, locator


def _listening(pid: int) -> list[int]:
    conns = psutil.Process(pid).net_connections(kind="inet")
    return sorted({c.laddr.port for c in conns if c.status == psutil.CONN_LISTEN})


def _serve(state_dir: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "cli.main", "serve", "--state-dir", str(state_dir), *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _startup_line(p: subprocess.Popen[str]) -> str:
    """The gateway's "listening on" line; a library may log before it (PyOpenGL does
    when MUJOCO_GL is set), so a few lines are read, not one."""
    assert p.stdout is not None
    for _ in range(20):
        line = p.stdout.readline()
        if "listening on" in line or not line:
            return line
    return ""


def _stop(p: subprocess.Popen[str]) -> str:
    p.terminate()
    try:
        out, _ = p.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
    return out


def _info(conf: zenoh.Config, timeout: float = 3.0) -> tuple[bool, list[str]]:
    """Whether ``_gateway/info`` answers through a session opened with ``conf``, and the
    routers that session sees."""
    try:
        s = zenoh.open(conf)
    except zenoh.ZError:
        return False, []
    try:
        ok = any(r.ok is not None for r in s.get("_gateway/info", timeout=timeout))
        return ok, [str(z) for z in s.info.routers_zid()]
    finally:
        s.close()


def _client(endpoint: str, ca: Path | None = None) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if ca is not None:
        c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(ca)))
    return c


@pytest.mark.slow
def test_a_tls_only_file_gives_a_tls_only_gateway(tmp_path: Path) -> None:
    certs = make_certs(tmp_path / "certs")
    port = free_port()
    cfg = tmp_path / "gateway.json5"
    cfg.write_text(
        f"""{{
  // What the issue's attacker found ignored: router mode and a TLS listener only.
  mode: "router",
  listen: {{ endpoints: ["tls/127.0.0.1:{port}"] }},
  transport: {{ link: {{ tls: {{
    listen_certificate: "{certs.cert}",
    listen_private_key: "{certs.key}",
    root_ca_certificate: "{certs.ca}",
  }} }} }},
}}
"""
    )
    p = _serve(tmp_path, "--zenoh-config", str(cfg))
    try:
        line = _startup_line(p)
        assert f"listening on tls/127.0.0.1:{port}" in line, line + _stop(p)
        assert _listening(p.pid) == [port]  # and nothing else: no plaintext listener
        ok, routers = _info(_client(f"tls/127.0.0.1:{port}", certs.ca))
        assert ok, "a TLS client with the CA gets the gateway's info"
        assert routers, "the gateway runs in the file's router mode"
        assert _info(_client(f"tcp/127.0.0.1:{port}"), 1.0) == (False, [])
    finally:
        out = _stop(p)
    assert "Traceback" not in out, out


@pytest.mark.slow
def test_a_flag_wins_over_the_file(tmp_path: Path) -> None:
    file_port, flag_port = free_port(), free_port()
    cfg = tmp_path / "gateway.json5"
    cfg.write_text(json.dumps({"listen": {"endpoints": [locator(file_port)]}}))
    p = _serve(tmp_path, "--zenoh-config", str(cfg), "--listen", locator(flag_port))
    try:
        assert f"listening on {locator(flag_port)}" in _startup_line(p)
        assert _listening(p.pid) == [flag_port]
        assert _info(_client(locator(flag_port)))[0]
    finally:
        _stop(p)


@pytest.mark.slow
def test_make_config_precedence(tmp_path: Path) -> None:
    cfg = tmp_path / "z.json5"
    cfg.write_text(
        '{mode: "client", scouting: {multicast: {enabled: true}},'
        " transport: {link: {rx: {max_message_size: 4096}}}}"
    )
    c = make_config(config_file=str(cfg), max_message_size=1 << 20)
    assert json.loads(c.get_json("mode")) == "client"
    assert json.loads(c.get_json("scouting/multicast/enabled")) is True  # the file's
    assert json.loads(c.get_json("scouting/gossip/enabled")) is False  # the default
    assert json.loads(c.get_json("transport/link/rx/max_message_size")) == 4096
    c = make_config(mode="peer", config_file=str(cfg), fallback_listen=["tcp/127.0.0.1:1"])
    assert json.loads(c.get_json("mode")) == "peer"  # the argument wins
    assert listen_endpoints(c) == ["tcp/127.0.0.1:1"]  # the file says nothing: fallback
    yaml_cfg = tmp_path / "z.yaml"
    yaml_cfg.write_text("listen:\n  endpoints: [tcp/127.0.0.1:2]\n")
    c = make_config(config_file=str(yaml_cfg), fallback_listen=["tcp/127.0.0.1:1"])
    assert listen_endpoints(c) == ["tcp/127.0.0.1:2"]
