"""``rgw check``, the conformance suite, as an owner runs it: a subprocess against a
gateway in a subprocess (its own free port and state directory).

Against ``rgw sim`` every check passes, with motion and the base, under both names
profiles (the SDK maps the names, so the suite is the same); the JUnit file parses with
the counts of the JSON report. Against a gateway without a robot (``--backend none``)
and a read-only one, the motion checks fail saying why and the exit status is 1. The
sim runs at ``--speed 3`` (the checks measure in the robot's time); under the plain
profile with its cameras small and slow (13 image topics at 15 Hz three times faster
than real time is more rendering than two shared cores do; the gateway declares the
rate it runs them at), under the sim profile without cameras (their checks are skipped
as unavailable, and say so).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest

from gateway.client import connect
from gateway.client.connection import query_info
from schemas import ENDPOINTS, MoveRobot_Goal

from .conftest import ROOT, GatewayProcess, free_port, locator

#: A run of the whole suite with motion takes about 15 s on a quiet machine; the bound
#: is for a machine shared by many.
RUN_TIMEOUT = 300


def _stop_without_group_accepted() -> bool:
    """Whether this tree's schemas accept StopMove with no motion group (ruling 24)."""
    try:
        msgspec.convert({"type": "StopMove"}, MoveRobot_Goal)
    except msgspec.ValidationError:
        return False
    return True


#: Checks that fail on this tree for a reason another change removes, with the reason.
#: Each is tolerated only while the reason holds, so the test tightens by itself.
EXPECTED_FAIL: dict[str, str] = (
    {}
    if _stop_without_group_accepted()
    else {"wholebody.stop_without_group": "ruling 24 is not implemented yet (issue 22)"}
)


def rgw_check(
    loc: str, *args: str, timeout: float = RUN_TIMEOUT
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cli.main", "check", "-e", loc, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def report(loc: str, *args: str) -> tuple[int, dict[str, Any]]:
    r = rgw_check(loc, "--json", *args)
    assert r.stdout, r.stderr
    return r.returncode, json.loads(r.stdout)


def by_status(rep: dict[str, Any], status: str) -> dict[str, str]:
    return {c["name"]: c["detail"] for c in rep["checks"] if c["status"] == status}


def camera_off(detail: str) -> bool:
    return "unavailable" in detail and ("camera" in detail or "/orbbec" in detail)


#: The sim's options under each names profile (see the module), and what the run skips:
#: the cameras' rates under the plain profile, whose renderer (niced below the gateway)
#: is starved on a loaded shared machine (1 frame in 10 s at a load average of 27); what
#: the cameras publish is still checked, and their rates are tests/test_cameras.py's.
SKIPS = {"sim": (), "plain": ("--skip", "rates./camera*", "--skip", "rates./orbbec*")}
PROFILES = {
    "sim": ("--no-cameras",),
    "plain": ("--camera", "all=64x48@2", "--camera", "resize=32x24",
              "--end-effector", "left=hand,right=gripper"),
}  # fmt: skip


@pytest.fixture(scope="module", params=sorted(PROFILES))
def sim(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[GatewayProcess, str]]:
    gp = GatewayProcess(
        free_port(),
        tmp_path_factory.mktemp(f"check-{request.param}"),
        "--speed", "3", "--names", request.param, *PROFILES[request.param],
        command="sim",
    )  # fmt: skip
    try:
        gp.wait_ready()
        started(gp, cameras="--no-cameras" not in PROFILES[request.param])
        yield gp, request.param
    finally:
        gp.stop()


def started(gp: GatewayProcess, cameras: bool, timeout: float = 120.0) -> None:
    """Wait until the sim's start-up has localized the robot and (``cameras``) its
    renderer runs: both start after the gateway answers; a robot is checked up."""
    wanted = {"/feedback/chassis_pose", *(("/camera/left_eye",) if cameras else ())}
    with connect(gp.locator, timeout=30) as robot:
        deadline = time.monotonic() + timeout
        info = robot.info
        while not wanted <= {e.plain_name for e in info.endpoints if e.available}:
            assert time.monotonic() < deadline, f"the sim never served {wanted}"
            time.sleep(0.2)
            info = query_info(robot.node, 10)


@pytest.mark.timeout(2 * RUN_TIMEOUT)
def test_every_check_passes_against_the_sim(
    sim: tuple[GatewayProcess, str], tmp_path: Path
) -> None:
    junit = tmp_path / "check.xml"
    gp, profile = sim
    code, rep = report(
        gp.locator, "--allow-motion", "--allow-base", "--junit", str(junit), *SKIPS[profile]
    )
    assert rep["names"] == profile
    failed = by_status(rep, "fail")
    assert failed.keys() == EXPECTED_FAIL.keys(), failed
    assert code == (1 if failed else 0)
    skipped = by_status(rep, "skip")
    passed = by_status(rep, "pass")
    if rep["names"] == "sim":
        assert all(camera_off(d) for d in skipped.values()), skipped
    else:  # every check ran, the cameras' images included
        assert not skipped, skipped
        assert "13 image topics" in passed["sensors.images"]
        # whichever tool is fitted moves: a hand on the left, a gripper on the right
        assert passed["hands.move_left"].startswith("left hand")
        assert passed["hands.move_right"].startswith("right gripper")
    # the motion checks ran: every part moved and came back
    for name in ("joints.neck", "joints.waist", "wholebody.move_primary", "wholebody.move_torso",
                 "wholebody.line_secondary", "wholebody.stop_move", "wholebody.stream",
                 "wholebody.cancel", "hands.move_left", "hands.move_right", "base.drive",
                 "base.watchdog"):  # fmt: skip
        assert name in passed, name
    assert "back" in passed["base.drive"] and "at rest" in passed["base.watchdog"]
    assert rep["names"] in ("sim", "plain") and rep["backend"] == "mujoco"
    # the JUnit file says the same
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite is not None
    assert int(suite.get("tests", -1)) == len(rep["checks"])
    assert int(suite.get("failures", -1)) == len(failed)
    assert int(suite.get("skipped", -1)) == len(skipped)
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert cases.keys() == {c["name"] for c in rep["checks"]}
    for name in failed:
        f = cases[name].find("failure")
        assert f is not None and f.get("message") == failed[name]


@pytest.fixture(scope="module")
def none_gateway(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GatewayProcess]:
    gp = GatewayProcess(free_port(), tmp_path_factory.mktemp("check-none"), "--backend", "none")
    try:
        gp.wait_ready()
        yield gp
    finally:
        gp.stop()


# a gateway to start (the module fixture) and a run: more than the default on a
# loaded machine
@pytest.mark.timeout(2 * RUN_TIMEOUT)
def test_without_a_robot_motion_fails_as_unavailable(none_gateway: GatewayProcess) -> None:
    code, rep = report(none_gateway.locator, "--allow-motion", "--allow-base")
    assert code == 1
    rows = {c["name"]: c for c in rep["checks"]}
    moving = [c for c in rep["checks"] if c["motion"] or c["base"]]
    assert moving
    for c in moving:
        assert c["status"] in ("fail", "skip") and "unavailable" in c["detail"], c
    assert all(c["status"] == "fail" for c in moving if c["base"])
    # every endpoint answers: refusing bad input, or listed unavailable with the reason
    endpoints = [c for c in rep["checks"] if c["name"].startswith("endpoints.")]
    assert len(endpoints) == sum(1 + len(e.aliases) for e in ENDPOINTS)
    for c in endpoints:
        assert c["status"] == "pass", c
    assert "unavailable" in rows["endpoints./feedback/joint"]["detail"]
    assert rows["gateway.size_first"]["status"] == "pass"


@pytest.mark.timeout(2 * RUN_TIMEOUT)
def test_the_exit_status_and_the_table(none_gateway: GatewayProcess) -> None:
    """Read-only against a gateway without a robot: nothing fails (what cannot be checked
    is skipped, saying why); the table has one row per check."""
    r = rgw_check(none_gateway.locator, "--only", "gateway", "--only", "joints")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "gateway.size_first" in r.stdout and "PASS" in r.stdout
    assert "joints.neck" in r.stdout and "--allow-motion" in r.stdout
    assert "checks:" in r.stdout.splitlines()[-1]


@pytest.mark.slow
def test_usage_and_no_gateway() -> None:
    nothing = locator(free_port())
    r = rgw_check(nothing, "--only", "no_such.check")
    assert r.returncode == 2 and "select no check" in r.stderr
    r = rgw_check(nothing, "--rate", "/feedback/joint=fast")
    assert r.returncode == 2 and "NAME=HZ" in r.stderr
    r = rgw_check(nothing)
    assert r.returncode == 6 and "nothing listens" in r.stderr
    r = rgw_check(nothing, "--list", "--only", "base")
    assert r.returncode == 0
    assert "base.drive [--allow-base]" in r.stdout and "base.odom" in r.stdout


@pytest.fixture(scope="module")
def read_only(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GatewayProcess]:
    gp = GatewayProcess(
        free_port(),
        tmp_path_factory.mktemp("check-ro"),
        "--speed", "3", "--no-cameras", "--read-only", "--joint-rate", "100",
        command="sim",
    )  # fmt: skip
    try:
        gp.wait_ready()
        started(gp, cameras=False)
        yield gp
    finally:
        gp.stop()


# a gateway to start (the module fixture) and a run: more than the default on a
# loaded machine
@pytest.mark.timeout(2 * RUN_TIMEOUT)
def test_a_read_only_gateway_fails_motion_clearly(read_only: GatewayProcess) -> None:
    code, rep = report(
        read_only.locator, "--allow-motion", "--allow-base",
        "--only", "wholebody", "--only", "hands", "--only", "joints.neck", "--only", "base",
    )  # fmt: skip
    assert code == 1
    for c in rep["checks"]:
        if c["motion"] or c["base"]:
            assert c["status"] == "fail" and c["detail"].startswith("read_only:"), c
        else:  # refusals are checked before read_only: they still name the field
            assert c["status"] == "pass", c


@pytest.mark.timeout(2 * RUN_TIMEOUT)
def test_rates_against_the_declared_ones(read_only: GatewayProcess) -> None:
    """The sim runs /feedback/joint at 100 Hz and says so on _gateway/info: measured
    against that, it passes; against the owner's 200 (``--rate``), it fails."""
    with connect(read_only.locator, timeout=30) as robot:
        declared = {e.plain_name: e.rate for e in robot.info.endpoints}
    assert declared["/feedback/joint"] == 100.0
    assert declared["/feedback/odom"] == 50.0 and declared["/imu/chassis/refined"] == 100.0
    assert declared["/control/move_robot"] == 0.0 and declared["/control/cmd_vel"] == 0.0
    code, rep = report(read_only.locator, "--only", "rates./feedback/joint")
    assert code == 0, rep
    assert "100.0 Hz in robot time (declared 100)" in rep["checks"][0]["detail"]
    code, rep = report(
        read_only.locator, "--only", "rates./feedback/joint", "--rate", "/feedback/joint=200"
    )
    assert code == 1, rep
    assert "below 70% of the --rate rate" in rep["checks"][0]["detail"]


# --- the library, without a gateway -------------------------------------------------


def test_the_registry_covers_the_catalog_and_checks_its_entries() -> None:
    from gateway.check import REGISTRY, select
    from gateway.check.registry import Check, RegistryError, register

    names = {c.name for c in REGISTRY}
    assert {f"endpoints.{n}" for e in ENDPOINTS for n in (e.name, *e.aliases)} <= names
    assert all(c.doc and c.summary for c in REGISTRY), [c.name for c in REGISTRY if not c.summary]
    with pytest.raises(RegistryError, match="registered twice"):
        register(Check("joints.neck", "1. Low-level joints", lambda ctx: ""))
    with pytest.raises(RegistryError, match=r"domain\.what"):
        Check("Neck", "1. Low-level joints", lambda ctx: "")
    with pytest.raises(RegistryError, match="section"):
        Check("joints.x", " ", lambda ctx: "")
    # a pattern is a glob, or a domain; read-only checks come first, the base last
    assert {c.name for c in select(["base"])} == {n for n in names if n.startswith("base.")}
    assert [c.name for c in select(["*quaternion*"])] == [
        "wholebody.ee_quaternions",
        "wholebody.refuse_quaternion",
    ]
    assert not select(["joints"], ["joints.*"])
    order = [(c.base, c.motion) for c in select()]
    assert order == sorted(order)


def test_junit_counts_and_atomic_write(tmp_path: Path) -> None:
    from gateway.check.report import write_junit
    from gateway.check.runner import Outcome

    rows = [
        Outcome("joints.a", "1", "pass", "ok", 0.1),
        Outcome("joints.b", "1", "fail", "it moved", 0.2, motion=True),
        Outcome("base.c", "4", "skip", "drives the base: run with --allow-base", 0.0, base=True),
    ]
    path = tmp_path / "r.xml"
    write_junit(path, rows)
    suite = ET.parse(path).getroot().find("testsuite")
    assert suite is not None
    assert (suite.get("tests"), suite.get("failures"), suite.get("skipped")) == ("3", "1", "1")
    cases = list(suite.iter("testcase"))
    assert [c.get("classname") for c in cases] == ["joints", "joints", "base"]
    failure = cases[1].find("failure")
    assert failure is not None and failure.get("message") == "it moved"
    assert [p.name for p in tmp_path.iterdir()] == ["r.xml"]  # no temporary left behind


def test_the_suite_needs_only_the_client_install() -> None:
    """``rgw check`` runs where only the client is installed (an owner's laptop): the
    suite imports nothing of the simulator's extra (the joint limits come from the
    robot's URDF on ``_gateway/robot_description``, not this package's description)."""
    code = (
        "import sys, gateway.check, cli.check; "
        "heavy = [m for m in ('mujoco', 'pinocchio', 'scipy', 'ruckig', 'gtsam') "
        "if m in sys.modules]; print(heavy); sys.exit(1 if heavy else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
