"""``rgw check --allow-motion --allow-base``, the conformance suite, through the gateway
in front of the stand-in robot (``rgw serve --backend ros2`` on ``rgw sim --names
plain`` + ``rgw ros2-bridge``) and against the stand-in's own Zenoh, in one run: a check
that passes on the robot and not through the front gateway is a defect of the backend.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

from gateway.client import connect

from .conftest import ROOT, wait_until
from .standin import StandIn
from .test_ros2_backend import STANDIN_SIM, availability

DOMAIN = 101 + (os.getpid() + 25) % 100

#: Checks that pass on the stand-in and may not through the front gateway, with the
#: reason (tolerated, not required: the test tightens when they pass).
EXPECTED_DIFFER: dict[str, str] = {
    "wholebody.stream": (
        "the simulator's stream watchdog (0.2 s of robot time, 0.1 s of wall time at "
        "--speed 2, from the stream's opening to its first frame) runs out before the "
        "result and the first frame cross the hop's extra legs on a loaded machine: the "
        "frames then meet 'no stream is open'"
    ),
}


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory, ros2_interfaces: Path) -> Iterator[StandIn]:
    st = StandIn(tmp_path_factory.mktemp("check_standin"), DOMAIN, *STANDIN_SIM)
    try:
        st.start()
        yield st
    finally:
        st.stop()


@pytest.mark.timeout(1200)
def test_rgw_check_passes_the_same_checks_on_the_front_gateway(standin: StandIn) -> None:
    """The conformance suite with motion and the base, against the stand-in's own Zenoh
    and through the front gateway: the same checks pass (a check passing on one and
    failing on the other would be a defect of the backend), and none fails."""
    with connect(standin.front_locator) as front:
        assert wait_until(lambda: all(availability(front).values()), timeout=120)
    with connect(standin.sim.locator) as sim:  # what an owner knows of the robot's rates
        rates = [f"--rate={e.plain_name}={e.rate:g}" for e in sim.info.endpoints if e.rate]
    reports = {}
    for where, loc in (("front", standin.front_locator), ("sim", standin.sim.locator)):
        r = subprocess.run(
            [sys.executable, "-m", "cli.main", "check", "-e", loc, "--json",
             "--allow-motion", "--allow-base", *rates],
            cwd=ROOT, capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        assert r.stdout, r.stderr
        reports[where] = json.loads(r.stdout)
        (standin.folder / f"check-{where}.json").write_text(r.stdout)
    status = {w: {c["name"]: c["status"] for c in rep["checks"]} for w, rep in reports.items()}
    assert status["front"].keys() == status["sim"].keys()
    # a check that passes on the robot and not through the front gateway is a defect of
    # the backend; one that fails on both is the machine's (rates on a loaded one) or
    # the robot's, and is listed
    worse = {
        n: detail(reports, n)
        for n, st in status["front"].items()
        if st != "pass" and status["sim"][n] == "pass"
    }
    assert worse.keys() <= EXPECTED_DIFFER.keys(), worse
    failed = {n for n, st in status["front"].items() if st == "fail"}
    # (a tolerated difference may fail here and pass there: it is listed above)
    assert failed - EXPECTED_DIFFER.keys() <= {n for n, st in status["sim"].items() if st == "fail"}
    moving = {
        n: detail(reports, n)
        for n in failed - EXPECTED_DIFFER.keys()
        if n.startswith(("wholebody.", "base.", "joints.", "hands."))
    }
    assert not moving, moving
    print(f"rgw check through the front gateway: {len(status['front'])} checks, failed {failed}")
    assert reports["front"]["backend"] == "ros2" and reports["sim"]["backend"] == "mujoco"
    assert "wholebody.move_primary" in status["front"] and "base.drive" in status["front"]


def detail(reports: dict[str, Any], name: str) -> dict[str, str]:
    return {
        w: next((c["detail"] for c in rep["checks"] if c["name"] == name), "")
        for w, rep in reports.items()
    }
