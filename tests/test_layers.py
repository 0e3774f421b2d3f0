"""The layering contract holds: ``lint-imports`` (import-linter) with pyproject's contracts.

Dependencies point one way (schemas <- gateway <- backends <- cli); the control core and
the robot description know no transport, server, client or ROS. CI runs only pytest, so
the contract is checked here.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT


def _lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    assert exe is not None, "lint-imports is missing: pip install -e '.[test]'"
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(
        [exe, "--no-cache"], cwd=root, env=env, capture_output=True, text=True, timeout=120
    )


@pytest.mark.slow
def test_import_contracts_hold() -> None:
    r = _lint_imports(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout


@pytest.mark.slow
def test_a_backward_import_breaks_the_contract(tmp_path: Path) -> None:
    """The contract can fail: a copy of the tree whose server imports backends breaks it."""
    for top in ("schemas", "gateway", "backends", "cli"):
        shutil.copytree(ROOT / top, tmp_path / top, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    server = tmp_path / "gateway" / "server.py"
    server.write_text(server.read_text() + "\nimport backends.sim  # noqa\n")
    r = _lint_imports(tmp_path)
    assert r.returncode != 0
    assert "the gateway never imports backends BROKEN" in r.stdout
