"""Backends as plug-ins: the entry-point group ``robot_gateway.backends``, the backends'
typed options, and an out-of-tree backend (examples/backend_plugin/) installed with pip
and served with ``rgw serve --backend example``."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from gateway.client import connect
from gateway.plugins import BackendPlugin, OptionError, UnknownBackend, load

from .conftest import ROOT, GatewayProcess, free_port, locator

EXAMPLE = ROOT / "examples" / "backend_plugin"


def rgw(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip


def test_builtins_are_plugins_with_typed_options() -> None:
    from backends.plugins import BUILTIN, MujocoOptions

    for name in ("none", "mujoco", "pinocchio"):
        assert isinstance(load(name, BUILTIN), BackendPlugin)
    sim = load("mujoco", BUILTIN)
    # a file's mapping, then -o pairs over it; each value a YAML scalar
    o = sim.configure({"speed": 3, "scene": "grasp"}, ["speed=0.5", "navigation=false"])
    assert o == MujocoOptions(speed=0.5, scene="grasp", navigation=False)
    with pytest.raises(OptionError, match=r"option speed: expected `float` >= 0"):
        sim.configure(None, ["speed=-1"])
    with pytest.raises(OptionError, match=r"option sped: not an option of this backend"):
        sim.configure({"sped": 2})
    with pytest.raises(OptionError, match=r"option joint_rate: expected `float`"):
        sim.configure(None, ["joint_rate=fast"])
    with pytest.raises(OptionError, match=r"option scene: .*one of grasp, obstacles, room"):
        sim.configure(None, ["scene=moon"])
    with pytest.raises(UnknownBackend, match=r"installed: .*mujoco, none, pinocchio"):
        load("nope", BUILTIN)


def test_the_project_registers_its_backends_as_entry_points() -> None:
    """pyproject.toml declares the built-ins in the group, as an out-of-tree one does."""
    import tomllib

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    from backends.plugins import BUILTIN

    assert declared["robot_gateway.backends"] == BUILTIN


def test_serve_refuses_a_bad_option_by_name_and_rule(tmp_path: Path) -> None:
    r = rgw("serve", "--backend", "mujoco", "-o", "joint_rate=5000")
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (
        "rgw serve: --backend mujoco: option joint_rate: expected `float` <= 1000.0"
    )
    cfg = tmp_path / "sim.yaml"
    cfg.write_text("speed: 2\ncameras: true\n")
    r = rgw("serve", "--backend", "mujoco", "--backend-config", str(cfg))
    assert r.returncode == 2
    assert "option cameras: not an option of this backend" in r.stderr
    r = rgw("serve", "--backend", "rover")
    assert r.returncode == 2
    assert "unknown backend 'rover'; installed: " in r.stderr


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """examples/backend_plugin installed with pip into a folder of its own (the test
    venv stays as it was); the gateway finds it through PYTHONPATH."""
    target = tmp_path_factory.mktemp("plugin") / "site"
    build = tmp_path_factory.mktemp("plugin-build")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
         "--no-index", "--target", str(target), str(EXAMPLE)],
        check=True, capture_output=True, timeout=300, cwd=build,
    )  # fmt: skip
    yield target


@pytest.mark.slow
def test_an_installed_plugin_is_listed_and_served(
    plugin_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PYTHONPATH", str(plugin_path))
    r = rgw("serve", "--backend", "list", env=None)
    assert r.returncode == 0, r.stderr
    assert "example: an example: 20 joints holding a pose" in r.stdout
    assert "-o rate=..." in r.stdout

    r = rgw("serve", "--backend", "example", "-o", "rate=0")
    assert r.returncode == 2
    assert "option rate: expected `float` > 0" in r.stderr

    cfg = tmp_path / "example.yaml"
    cfg.write_text("rate: 50\npose: -0.2\n")
    gp = GatewayProcess(
        free_port(), tmp_path, "--backend", "example", "--backend-config", str(cfg),
        "-o", "pose=0.3",
    )  # fmt: skip
    try:
        gp.wait_ready()
        with connect(locator(gp.port), timeout=30) as robot:
            assert robot.info.backend == "example"
            msg = robot.next("/feedback/joint", timeout=30)
            assert msg.position == [0.3] * 20  # -o wins over the file
    finally:
        log = gp.stop()
    assert "backend example" in log
