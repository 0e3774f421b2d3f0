"""The CLI page tells the truth: its joint table is the robot description's, and every
message in its recipes (and the README's) is one `rgw` accepts."""

from __future__ import annotations

import re
import shlex

import pytest

from cli import names
from cli.client_cmds import check
from cli.inputs import message
from gateway.robot.description import BY_JOINT
from schemas import ACTIONS, JOINT_NAMES, SERVICES, message_type
from schemas.wholebody import MOTION_GROUPS

from .conftest import ROOT

DOC = (ROOT / "docs" / "cli.md").read_text()
README = (ROOT / "README.md").read_text()


def test_joint_table_is_the_description() -> None:
    table = DOC.split("<!-- joint-table")[1].split("<!-- /joint-table -->")[0]
    rows = [r for r in table.splitlines() if re.match(r"\| \d+ \|", r)]
    assert len(rows) == len(JOINT_NAMES)
    for i, (row, name) in enumerate(zip(rows, JOINT_NAMES, strict=True)):
        cells = [c.strip() for c in row.strip("|").split("|")]
        link = BY_JOINT[name]
        groups = [g for g in ("Torso", "Primary", "Secondary") if name in MOTION_GROUPS[g]]
        group = groups[0] if groups else "WholeBody"
        assert cells == [
            str(i),
            name,
            group,
            f"{link.range[0]:+.2f}",
            f"{link.range[1]:+.2f}",
            f"{link.velocity:g}",
            f"{link.effort:g}",
        ], row


def commands(text: str) -> list[list[str]]:
    """Every `rgw pub|call|action NAME MESSAGE` line of the code blocks."""
    out = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for line in block.splitlines():
            if not line.startswith("rgw "):
                continue
            words = shlex.split(line, comments=True)
            if len(words) >= 4 and words[1] in ("pub", "call", "action"):
                out.append(words)
    return out


@pytest.mark.parametrize("words", commands(DOC) + commands(README), ids=lambda w: " ".join(w[1:3]))
def test_every_documented_message_is_accepted(words: list[str]) -> None:
    verb, name, text = words[1], words[2], words[3]
    if name.startswith("_sim/"):  # the simulator's own services (rgw list --sim)
        from schemas.protocol import SIM_REQUESTS

        check(message(text, SIM_REQUESTS[name]), SIM_REQUESTS[name])
        return
    kind = {"pub": "sub", "call": "srv", "action": "act"}[verb]
    e = names.endpoint(name, (kind,))
    type_ = (
        message_type(e)
        if kind == "sub"
        else SERVICES[e.type].Request
        if kind == "srv"
        else ACTIONS[e.type].Goal
    )
    check(message(text, type_), type_)  # raises CliError with the field if not


def test_readme_links_the_cli_page() -> None:
    assert "docs/cli.md" in README
    assert len(commands(DOC)) >= 12  # the parser finds the recipes
