"""A wheel of the project, installed outside the checkout, runs.

CI installs the project editable (``pip install -e``), which would hide a wheel that
lacks a subpackage: the editable finder serves every module straight from the source
tree. So this test builds the wheel from a copy of the sources, installs it into a fresh
venv in a temporary folder and runs the installed ``rgw`` and ``python`` there, from a
folder outside the tree, with ``PYTHONPATH`` unset.

How the fresh venv gets its dependencies, fast and offline: it is created without pip,
and one ``.pth`` file adds the running venv's site-packages after its own, followed by
copies of that venv's other ``.pth`` files (pinocchio's cmeel prefix, the ROS wheels'
bootstrapper) but NOT the editable install's, whose finder would otherwise answer for
any module missing from the wheel. The wheel is installed with the running venv's pip
into the fresh venv's own site-packages, so its modules come first on ``sys.path``; the
test checks that every imported subpackage lives there.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from gateway.client import connect

from .conftest import ROOT, free_port, locator

#: the top-level packages the wheel must carry (pyproject's packages.find)
TOP = ("schemas", "gateway", "backends", "cli")


def _subpackages() -> list[str]:
    found = []
    for top in TOP:
        for init in sorted((ROOT / top).rglob("__init__.py")):
            rel = init.parent.relative_to(ROOT)
            if "__pycache__" not in rel.parts:
                found.append(".".join(rel.parts))
    return found


def _venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A fresh venv holding the project's wheel (not editable); yields its folder."""
    base = tmp_path_factory.mktemp("packaging")
    src = base / "src"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "__pycache__", "*.egg-info", "build", "dist", ".*_cache"
        ),
    )
    dist = base / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "--no-index", "-w", str(dist), str(src)],
        check=True, cwd=base, env=_clean_env(), capture_output=True, timeout=180,
    )  # fmt: skip
    (wheel,) = dist.glob("robot_gateway-*.whl")

    venv = base / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--without-pip", str(venv)],
        check=True, env=_clean_env(), timeout=60,
    )  # fmt: skip
    purelib = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = Path(
        subprocess.run(
            [str(_venv_python(venv)), "-c", purelib],
            check=True, capture_output=True, text=True, env=_clean_env(),
        ).stdout.strip()
    )  # fmt: skip
    deps = Path(sysconfig.get_paths()["purelib"])
    # "00-" sorts first: the running venv's modules are importable for the .pth lines after
    (site / "00-robot-gateway-deps.pth").write_text(f"{deps}\n")
    for pth in sorted(deps.glob("*.pth")):
        if not pth.name.startswith("__editable__"):
            shutil.copy(pth, site / pth.name)

    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(_venv_python(venv)), "install", "-q",
         "--no-deps", "--no-index", "--ignore-installed", str(wheel)],
        check=True, cwd=base, env=_clean_env(), capture_output=True, timeout=180,
    )  # fmt: skip
    yield venv


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _run(venv: Path, *args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        list(args), cwd=venv, env=_clean_env(), capture_output=True, text=True, timeout=timeout
    )


def test_wheel_imports_every_subpackage(installed: Path) -> None:
    names = _subpackages()
    assert {"gateway.control", "gateway.ros2", "backends.sim"} <= set(names)
    script = (
        "import importlib, json, sys\n"
        f"names = {names!r}\n"
        "print(json.dumps({n: importlib.import_module(n).__file__ for n in names}))\n"
    )
    r = _run(installed, str(_venv_python(installed)), "-c", script)
    assert r.returncode == 0, r.stderr
    files = json.loads(r.stdout)
    site = installed.resolve()
    for name, file in files.items():
        assert Path(file).resolve().is_relative_to(site), f"{name} came from {file}"
    # the markers that tell type checkers the packages are typed come along
    for top in TOP:
        assert (Path(files[top]).parent / "py.typed").is_file(), top


def test_installed_rgw_list_and_bridge_help(installed: Path) -> None:
    rgw = str(installed / "bin" / "rgw")
    r = _run(installed, rgw, "list", "--json")
    assert r.returncode == 0, r.stderr
    names = {e["name"] for e in json.loads(r.stdout)}
    assert "/control/move_robot" in names and "/feedback/joint" in names
    r = _run(installed, rgw, "ros2-bridge", "--help")
    assert r.returncode == 0, r.stderr
    assert "ros2-bridge" in r.stdout


def test_installed_wheel_declares_the_backends_as_entry_points(installed: Path) -> None:
    """The wheel's metadata names the built-in backends in the plug-in group (no
    fallback: what an out-of-tree backend's wheel does)."""
    script = (
        "from importlib.metadata import entry_points\n"
        "print(sorted(ep.name for ep in entry_points(group='robot_gateway.backends')))\n"
    )
    r = _run(installed, str(_venv_python(installed)), "-c", script)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "['mujoco', 'none', 'pinocchio', 'ros2']"
    r = _run(installed, str(installed / "bin" / "rgw"), "serve", "--backend", "list")
    assert r.returncode == 0, r.stderr
    assert "pinocchio: the 20 joints integrated with Pinocchio" in r.stdout


def test_installed_rgw_sim_answers_info(installed: Path, tmp_path: Path) -> None:
    port = free_port()
    log = (tmp_path / "sim.log").open("w")
    proc = subprocess.Popen(
        [str(installed / "bin" / "rgw"), "sim", "--listen", locator(port),
         "--state-dir", str(tmp_path / "state")],
        cwd=installed, env=_clean_env(), stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        info = None
        while info is None and time.monotonic() < deadline and proc.poll() is None:
            try:
                with connect(locator(port), timeout=2) as robot:
                    info = robot.info
            except Exception:  # not up yet: keep polling until the deadline
                time.sleep(0.2)
        assert proc.poll() is None, (tmp_path / "sim.log").read_text()
        assert info is not None, (tmp_path / "sim.log").read_text()
        assert info.backend == "mujoco"
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()
