"""The base install is the client: ``pip install robot-gateway`` with no extras, into a
Python 3.12 venv (what a LeRobot process or a web back end has), talks to a gateway of
this venv (``rgw sim``, ``rgw serve``) and carries none of the simulator's libraries.

Slow (it builds the project and installs its few dependencies into a fresh venv, a
minute or more): marked ``slow`` so a quick tier can leave it out with
``-m "not slow"``; the default suite runs it. It skips only where no Python 3.12 is to
be found (pyenv's, or ``python3.12`` on PATH).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from gateway.client import connect
from schemas import CONTRACT_VERSION

from .conftest import ROOT, GatewayProcess, free_port

pytestmark = pytest.mark.slow

#: what the base install must not pull (the issue's list, as pip names them)
HEAVY = ("mujoco", "pin", "gtsam", "scipy", "scikit-image", "foxglove-sdk", "mcap", "ruckig")


def python312() -> str | None:
    """A Python 3.12 interpreter: pyenv's (``pyenv root``/versions/3.12.*), else PATH's."""
    roots = [Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))]
    pyenv = shutil.which("pyenv")
    if pyenv:
        r = subprocess.run([pyenv, "root"], capture_output=True, text=True, check=False)
        if r.returncode == 0 and r.stdout.strip():
            roots.insert(0, Path(r.stdout.strip()))
    for root in roots:
        for exe in sorted((root / "versions").glob("3.12*/bin/python3.12"), reverse=True):
            if exe.is_file():
                return str(exe)
    return shutil.which("python3.12")


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.pop("VIRTUAL_ENV", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="module")
def client_venv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A Python 3.12 venv with ``pip install .`` (a copy of this tree), no extras."""
    py = python312()
    if py is None:
        pytest.skip("no Python 3.12 here (pyenv or python3.12 on PATH)")
    base = tmp_path_factory.mktemp("client-install")
    src = base / "src"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "__pycache__", "*.egg-info", "build", "dist", ".*_cache"
        ),
    )
    venv = base / "venv"
    subprocess.run([py, "-m", "venv", str(venv)], check=True, env=_env(), timeout=120)
    r = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "-q",
         "--disable-pip-version-check", str(src)],
        cwd=base, env=_env(), capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    yield venv


def run(venv: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """A command of the client venv, run from its folder (outside the source tree)."""
    exe = args[0] if args[0].startswith("/") else str(venv / "bin" / args[0])
    return subprocess.run(
        [exe, *args[1:]], cwd=venv, env=_env(), capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip


def test_base_install_has_no_simulator(client_venv: Path) -> None:
    r = run(client_venv, "python", "-m", "pip", "list", "--format", "json")
    assert r.returncode == 0, r.stderr
    names = {p["name"].lower() for p in json.loads(r.stdout)}
    assert "robot-gateway" in names and "eclipse-zenoh" in names
    assert not names & set(HEAVY), sorted(names & set(HEAVY))
    # the installed package, not this tree: the client modules come from the venv
    script = "import gateway.client, sys; print(sys.version_info[:2], gateway.client.__file__)"
    r = run(client_venv, "python", "-c", script)
    assert r.returncode == 0, r.stderr
    assert "(3, 12)" in r.stdout and str(client_venv) in r.stdout


def test_a_command_without_its_extra_says_which_to_install(client_venv: Path) -> None:
    r = run(client_venv, "rgw", "sim")
    assert r.returncode == 8, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "install robot-gateway[sim]" in lines[0] and lines[0].startswith("rgw sim: ")
    assert r.stdout == ""
    for argv, extra in (
        (("serve", "--backend", "mujoco"), "sim"),
        (("urdf",), "sim"),
        (("view",), "view"),
        (("play", "x.mcap"), "record"),
        (("ros2-bridge",), "ros2"),
    ):
        r = run(client_venv, "rgw", *argv)
        assert r.returncode == 8, (argv, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert f"install robot-gateway[{extra}]" in r.stderr, r.stderr
    # the client commands need nothing more
    r = run(client_venv, "rgw", "list")
    assert r.returncode == 0, r.stderr
    assert "/control/move_robot" in r.stdout
    r = run(client_venv, "rgw", "serve", "--backend", "list")
    assert r.returncode == 0, r.stderr
    assert "mujoco: " in r.stdout and "(needs robot-gateway[sim])" in r.stdout


def test_plain_zenoh_example_from_the_client_venv(client_venv: Path, tmp_path: Path) -> None:
    gp = GatewayProcess(free_port(), tmp_path)  # this venv's `rgw serve`
    try:
        gp.wait_ready()
        r = run(client_venv, "python", str(ROOT / "examples" / "plain_zenoh.py"), gp.locator)
    finally:
        gp.stop()
    assert r.returncode == 0, r.stderr
    assert f"contract {CONTRACT_VERSION}" in r.stdout
    assert "send_goal -> accepted=True" in r.stdout and "result: status 4" in r.stdout


def test_sdk_snippet_and_echo_from_the_client_venv(client_venv: Path, tmp_path: Path) -> None:
    """The README's SDK snippet and ``rgw echo``, in the 3.12 venv, against this venv's
    ``rgw sim``."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(from gateway.client import connect.*?)```", text, re.S)
    assert block is not None
    gp = GatewayProcess(free_port(), tmp_path, "--speed", "2", "--no-cameras", command="sim")
    try:
        gp.wait_ready(timeout=90)
        with connect(gp.locator, timeout=60) as robot:  # the loop runs: state flows
            robot.next("/feedback/robot_server_state", timeout=60)
        code = block.group(1).replace("tcp/127.0.0.1:7447", gp.locator)
        r = run(client_venv, "python", "-c", code, timeout=180)
        assert r.returncode == 0, r.stderr
        assert "success=True" in r.stdout
        r = run(client_venv, "rgw", "echo", "/feedback/joint", "--once", "--connect", gp.locator)
        assert r.returncode == 0, r.stderr
        assert "BUTTOCK" in r.stdout
    finally:
        gp.stop()
