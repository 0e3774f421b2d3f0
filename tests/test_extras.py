"""The install's pieces, quickly (tests/test_client_install.py makes the real base venv):
the client commands import none of the extras' modules, and a command whose extra is
missing says which to install, in one line, exit 8 (here with the modules hidden from
this venv's import system, as if not installed)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from cli.extras import EXTRAS

from .conftest import ROOT, free_port

#: what a client command must not import: every extra's modules, and Zenoh (only the
#: commands that talk to a gateway need it, and only once the TCP probe found one)
HEAVY = sorted({m for mods in EXTRAS.values() for m in mods} | {"zenoh"})

LOADED = """
import sys
from cli.main import main
try:
    code = main(sys.argv[1:])
except SystemExit as e:
    code = e.code
heavy = {heavy!r}
print("LOADED", sorted(m for m in sys.modules if m.split(".")[0] in heavy))
print("CODE", code)
"""

HIDDEN = """
import importlib.abc, sys
hidden = set(sys.argv[1].split(","))

class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in hidden:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None

sys.meta_path.insert(0, Hide())
import importlib.util
_find = importlib.util.find_spec
def find_spec(name, package=None):
    return None if name.split(".")[0] in hidden else _find(name, package)
importlib.util.find_spec = find_spec
from cli.main import main
sys.exit(main(sys.argv[2:]))
"""


def run(script: str, *argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", script, *argv],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


@pytest.mark.parametrize(
    "argv",
    [["list"], ["echo", "--help"], ["schema", "/feedback/joint"], ["info", "--connect", "X"]],
)
def test_client_commands_import_no_extra(argv: list[str]) -> None:
    argv = [a.replace("X", f"127.0.0.1:{free_port()}") for a in argv]
    r = run(LOADED.format(heavy=HEAVY), *argv)
    assert "LOADED []" in r.stdout, r.stdout + r.stderr
    assert ("CODE 6" if argv[0] == "info" else "CODE 0") in r.stdout, r.stdout + r.stderr


@pytest.mark.parametrize(
    ("hidden", "argv", "extra"),
    [
        ("mujoco", ["sim"], "sim"),
        ("gtsam", ["sim"], "sim"),
        ("pinocchio", ["serve", "--backend", "pinocchio"], "sim"),
        ("mujoco", ["urdf"], "sim"),
        ("foxglove", ["view"], "view"),
        ("mcap", ["record"], "record"),
        ("mcap", ["play", "run.mcap"], "record"),
        ("rclpy", ["ros2-bridge"], "ros2"),
    ],
)
def test_a_missing_extra_is_one_line_and_exit_8(hidden: str, argv: list[str], extra: str) -> None:
    r = run(HIDDEN, hidden, *argv)
    assert r.returncode == 8, r.stdout + r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith(f"rgw {argv[0]}: "), line
    assert line.endswith(
        f"{hidden} is not installed; install robot-gateway[{extra}]: "
        f"pip install 'robot-gateway[{extra}]'"
    ), line
    assert r.stdout == ""


def test_an_import_of_a_missing_extra_that_slips_past_is_the_same_line() -> None:
    """``cli.main`` turns a ModuleNotFoundError of an extra's module, raised by a
    command that did not check first, into the line (never a traceback)."""
    from cli.extras import missing_extra

    e = ModuleNotFoundError("No module named 'mcap.reader'", name="mcap.reader")
    assert missing_extra(e) == (
        "mcap is not installed; install robot-gateway[record]: pip install 'robot-gateway[record]'"
    )
    assert missing_extra(ModuleNotFoundError("x", name="yourlib")) is None
    assert missing_extra(ValueError("mujoco")) is None


def test_the_test_extra_installs_every_extra() -> None:
    """``pip install -e ".[test]"`` (README, .ci/run) must bring what every test needs:
    each extra the CLI names, and ``[all]`` the same."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    for name in ("test", "all"):
        (self_ref,) = [r for r in extras[name] if r.startswith("robot-gateway[")]
        named = set(self_ref.removeprefix("robot-gateway[").removesuffix("]").split(","))
        assert named == set(EXTRAS), (name, named)
    assert set(EXTRAS) <= set(extras)
    base = " ".join(project["dependencies"]).lower()
    for heavy in ("mujoco", "pin>", "gtsam", "scipy", "foxglove", "mcap", "ros-kilted"):
        assert heavy not in base, heavy
