"""The docs' snippets run as written: every fenced Python block of README.md, docs/sdk.md
and docs/cli.md runs against one ``rgw sim`` for the module (its locator put in place
of ``tcp/127.0.0.1:7447``), unless an HTML comment on the line before it says why it
cannot (``<!-- not runnable: REASON -->``); and docs/cli.md's arm recipe works from any
earlier state."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from .conftest import ROOT, GatewayProcess, free_port

PAGES = ("README.md", "docs/sdk.md", "docs/cli.md")
DEFAULT = "tcp/127.0.0.1:7447"
_FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
_MARK = re.compile(r"<!--\s*not runnable:\s*(?P<why>.*?)\s*-->\s*$")


def blocks() -> list[tuple[str, int, str, str | None]]:
    """(page, line, code, why not runnable or None) for each fenced Python block."""
    out = []
    for page in PAGES:
        text = (ROOT / page).read_text(encoding="utf-8")
        for m in _FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            before = [ln for ln in text[: m.start()].splitlines() if ln.strip()]
            mark = _MARK.search(before[-1]) if before else None
            out.append((page, line, m.group(1), mark.group("why") if mark else None))
    return out


BLOCKS = blocks()
RUNNABLE = [(p, n, code) for p, n, code, why in BLOCKS if why is None]


def test_every_block_runs_or_says_why_not() -> None:
    assert RUNNABLE, "no runnable Python block found"
    for page, line, _, why in BLOCKS:
        assert why is None or len(why) >= 10, f"{page}:{line}: give the reason in words"


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GatewayProcess]:
    gp = GatewayProcess(free_port(), tmp_path_factory.mktemp("docs"), "--no-cameras", command="sim")
    try:
        gp.wait_ready(timeout=90)
        yield gp
    finally:
        gp.stop()


@pytest.mark.parametrize(
    ("page", "line", "code"), RUNNABLE, ids=[f"{p}:{n}" for p, n, _ in RUNNABLE]
)
def test_the_block_runs(sim: GatewayProcess, page: str, line: int, code: str) -> None:
    out = subprocess.run(
        [sys.executable, "-c", code.replace(DEFAULT, sim.locator)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert out.returncode == 0, f"{page}:{line}:\n{out.stderr}"


def _recipe(title: str) -> list[list[str]]:
    """The ``rgw`` lines of docs/cli.md's shell block under ``### title``."""
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    section = text.split(f"### {title}\n", 1)[1]
    block = section.split("```sh\n", 1)[1].split("```", 1)[0]
    return [shlex.split(ln, comments=True) for ln in block.splitlines() if ln.startswith("rgw ")]


def _rgw(sim: GatewayProcess, args: list[str]) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "cli.main", *args[1:]]
    if args[1] not in ("schema", "list"):
        cmd += ["--connect", sim.locator]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)


def test_the_arm_recipe_from_another_state(sim: GatewayProcess, tmp_path: Path) -> None:
    # the README's snippet leaves the torso at [0.05, -0.1, 0.05]: the recipe's line move
    # (a pose written out) then went somewhere else
    lines = _recipe("Move an arm")
    assert any("MoveLine" in " ".join(a) for a in lines)
    away = "{type: MoveJoint, motion_group: Torso, target: [0.05, -0.1, 0.05]}"
    assert _rgw(sim, ["rgw", "action", "/control/move_robot", away]).returncode == 0
    shown = None
    for args in lines:
        out = _rgw(sim, args)
        assert out.returncode == 0, f"{shlex.join(args)}:\n{out.stdout}{out.stderr}"
        if "ee_pose" in args:
            shown = [float(x) for x in re.findall(r"-?\d+\.\d+", out.stdout)[:3]]
    # the pose the page prints (and writes into the MoveLine) is the one the robot has
    assert shown is not None
    assert shown == pytest.approx([0.405, 0.324, 1.243], abs=0.005), shown
