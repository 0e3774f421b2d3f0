"""The supervisor owns the start-up mode and its file (``supervisor.json`` in the state
directory): a backend asks for the mode a new state directory begins with
(``Backend.initial_startup_mode``, the sim's AUTONOMOUS on its first start, ruling 15)
and never writes the file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gateway.client import connect
from gateway.provider import NullBackend
from gateway.server import Gateway

from .conftest import ROOT, free_port, locator


class Wants(NullBackend):
    def __init__(self, mode: int | None) -> None:
        self.mode = mode

    def initial_startup_mode(self) -> int | None:
        return self.mode


def startup_of(backend: NullBackend, state: Path) -> int:
    port = free_port()
    gw = Gateway(backend, listen=[locator(port)], state_dir=state)
    try:
        with connect(locator(port), timeout=20) as robot:
            st = robot.next("/supervisor/system_status", timeout=10)
            return int(st.startup_mode.mode)
    finally:
        gw.close()


@pytest.mark.slow
def test_a_new_state_directory_begins_with_the_backends_mode(tmp_path: Path) -> None:
    assert startup_of(Wants(4), tmp_path) == 4
    # the supervisor wrote it, and it is the file that counts from now on
    assert json.loads((tmp_path / "supervisor.json").read_text()) == {"startup_mode": 4}
    assert startup_of(Wants(1), tmp_path) == 4
    other = tmp_path / "other"  # a backend with no wish: STANDBY, nothing written
    assert startup_of(Wants(None), other) == 99
    assert not (other / "supervisor.json").exists()


def test_no_backend_writes_the_startup_mode_file() -> None:
    for path in sorted((ROOT / "backends").rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        assert "supervisor.json" not in text and '"startup_mode"' not in text, path
