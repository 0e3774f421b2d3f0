"""The wire contract seen by a client in another process with plain zenoh and JSON."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from schemas import CONTRACT_VERSION

from .conftest import ROOT, GatewayProcess, free_port


@pytest.mark.slow
def test_plain_zenoh_json_client(tmp_path: Path) -> None:
    # Publications (feedback, status, events) come in the gateway's output encoding: a
    # client that reads JSON only asks for a gateway that publishes JSON.
    gp = GatewayProcess(free_port(), tmp_path, "--encoding", "json")
    try:
        gp.wait_ready()
        proc = subprocess.run(
            [sys.executable, str(ROOT / "tests" / "plain_client.py"), gp.locator, ""],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        log = gp.stop()
    assert proc.returncode == 0, proc.stderr + log
    steps = {d["step"]: d for d in map(json.loads, proc.stdout.splitlines())}

    info = steps["info"]
    assert info["encoding"] == "application/json"
    assert info["ok"]["contract_version"] == CONTRACT_VERSION
    assert info["ok"]["names"] == "plain"  # the null backend has no simulator
    assert len(info["ok"]["endpoints"]) == 60  # 57, the /auto_charging alias, 2 sim extras

    for step, field, code in (
        ("bad_request", "map_name", "bad_value"),
        ("unknown_field", "x", "unknown_field"),
        ("malformed", "", "malformed"),
    ):
        s = steps[step]
        assert s["encoding"] == "application/json", step
        assert s["err"]["field"] == field and s["err"]["code"] == code, s
        assert s["err"]["message"]
    assert steps["unavailable"]["err"]["code"] == "unavailable"
    assert "/mapping_node/start_mapping" in steps["unavailable"]["err"]["message"]

    rej = steps["rejected"]["ok"]
    assert rej["accepted"] is False
    assert rej["message"].startswith("goal.target_mode.mode")

    assert steps["accepted"]["ok"]["accepted"] is True
    res = steps["result"]
    assert res["ok"]["status"] == 4
    assert res["ok"]["result"]["success"] is True
    assert "AUTONOMOUS" in res["ok"]["result"]["message"]
    progress = [f["feedback"]["progress"] for f in res["feedback"]]
    assert progress == sorted(progress) and progress[-1] == 100.0 and len(progress) >= 2
    assert 4 in res["statuses"] and 2 in res["statuses"]
    assert steps["result_again"]["ok"] == res["ok"]
    assert steps["cancel_terminated"]["ok"]["return_code"] == 3
    assert steps["cancel_unknown"]["ok"]["return_code"] == 2
    assert steps["cancel"]["ok"]["return_code"] == 0
    assert len(steps["cancel"]["ok"]["goals_canceling"]) == 1
    assert steps["canceled_result"]["ok"]["status"] == 5

    ev = steps["event"]["events"]
    assert ev and ev[0]["source"] == "/control/cmd_vel"
    assert ev[0]["field"] == "linear.x" and ev[0]["code"] == "out_of_range"
    assert "[-1, 1] m/s" in ev[0]["message"]


@pytest.mark.slow
def test_startup_mode_survives_a_restart(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from gateway.client import connect

    gp = GatewayProcess(free_port(), tmp_path)
    try:
        gp.wait_ready()
        with connect(gp.locator) as robot:
            r = robot.action(
                "/supervisor/change_system_mode",
                {"target_mode": {"mode": 4}, "startup": True},
                timeout=30,
            )
            assert r.status == 4
    finally:
        gp.stop()
    assert json.loads((tmp_path / "supervisor.json").read_text()) == {"startup_mode": 4}
    gp = GatewayProcess(free_port(), tmp_path)
    try:
        gp.wait_ready()
        with connect(gp.locator) as robot:
            st = robot.subscribe("/supervisor/system_status").wait(timeout=5)
            assert st.current_mode.mode == 4 and st.startup_mode.mode_name == "ACT"
    finally:
        gp.stop()
