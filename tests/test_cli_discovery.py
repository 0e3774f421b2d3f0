"""Finding one's way with ``rgw``: schemas by endpoint name, example messages, shell
completion, ``rgw doctor`` with no gateway."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from cli import exitcodes
from cli.inputs import message
from schemas import ACTIONS, BY_NAME, SERVICES

from .conftest import free_port, locator
from .test_cli import rgw
from .test_cli_errors import Run


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]) -> Run:
    return Run(capsys)


def test_schema_of_an_action_by_name(run: Run) -> None:
    code, out, _ = run("schema", "/control/move_robot")
    assert code == 0
    doc = json.loads(out)
    assert doc["type"] == "robot_interfaces/action/MoveRobot"
    assert {"goal", "result", "feedback"} <= set(doc)
    assert "motion_group" in doc["goal"]["$defs"]["MoveRobot_Goal"]["properties"]
    code, out, _ = run("schema", "control/set_property_sim")  # a twin, no leading slash
    assert code == 0 and {"request", "response"} <= set(json.loads(out))
    code, _, err = run("schema", "/control/move_robto")
    assert code == exitcodes.USAGE and "did you mean /control/move_robot" in err


@pytest.mark.parametrize(
    "name", ["/control/move_robot", "/control/set_property", "/control/cmd_vel", "/auto_charging"]
)
def test_proto_is_a_message_to_edit(run: Run, name: str) -> None:
    code, out, _ = run("schema", "--proto", name)
    assert code == 0 and out.count("\n") == 1 and out.startswith("{")
    e = BY_NAME[name]
    part = (
        ACTIONS[e.type].Goal
        if e.kind == "act"
        else SERVICES[e.type].Request
        if e.kind == "srv"
        else None
    )
    if part is not None:  # it parses back as the goal/request, fields and enums intact
        assert set(message(out, part)) == {f for f in part.__struct_fields__}


@pytest.mark.slow
def test_completion_scripts(tmp_path: Path) -> None:
    bash = rgw("completion", "bash")
    assert bash.returncode == 0
    script = tmp_path / "rgw.bash"
    script.write_text(bash.stdout)

    def complete(line: str) -> list[str]:
        words = line.split(" ")
        cmd = (
            f"source {script}; COMP_WORDS=({' '.join(words)}); COMP_CWORD={len(words) - 1}; "
            f'COMP_LINE="{line}"; COMP_POINT=${{#COMP_LINE}}; _shtab_rgw; '
            'printf "%s\\n" "${COMPREPLY[@]}"'
        )
        out = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, check=True)
        return out.stdout.split()

    assert "action" in complete("rgw ac")
    assert {"doctor"} <= set(complete("rgw do"))
    assert complete("rgw echo /feedback/jo") == ["/feedback/joint", "/feedback/joint_sim"]
    assert "/control/move_robot" in complete("rgw action /control/mo")
    assert "/control/move_robot" not in complete("rgw echo /control/mo")
    assert "--field" in complete("rgw echo --fi")
    zsh = rgw("completion", "zsh")
    assert zsh.returncode == 0 and zsh.stdout.startswith("#compdef rgw")
    assert "/control/set_property" in zsh.stdout and "sensor_msgs/msg/JointState" in zsh.stdout
    if shutil.which("zsh"):
        (tmp_path / "_rgw").write_text(zsh.stdout)
        assert subprocess.run(["zsh", "-n", str(tmp_path / "_rgw")]).returncode == 0


def test_doctor_with_no_gateway(run: Run) -> None:
    dead = locator(free_port())
    code, out, _ = run("doctor", "--connect", dead)
    assert code == exitcodes.NO_GATEWAY
    assert "FAIL" in out and "connection refused" in out and "rgw sim" in out
    code, out, _ = run("doctor", "--connect", dead, "--json")
    rep = json.loads(out)
    assert code == exitcodes.NO_GATEWAY and rep["exit"] == exitcodes.NO_GATEWAY
    assert rep["checks"][0]["name"] == "gateway" and rep["checks"][0]["level"] == "fail"


def test_schema_as_text_like_interface_show(run: Run) -> None:
    code, out, _ = run("schema", "/control/move_robot", "--text")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("/control/move_robot  (act, robot_interfaces/action/MoveRobot")
    assert "goal: MoveRobot_Goal" in out and "feedback: MoveRobot_Feedback" in out
    # "" for StopMove alone (ruling 24)
    assert '  motion_group: "" | BothArms | Primary | Secondary | Torso | WholeBody = ""' in lines
    assert "  target: float[] = []" in lines
    code, out, _ = run("schema", "std_msgs/msg/Header", "--text")
    assert code == 0 and "    nanosec: int [0, 1000000000) = 0" in out.splitlines()
