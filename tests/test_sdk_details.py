"""What a new user of the SDK trips on (issue 26, issue 21 item 4): a script without
``with`` exits, errors are the documented ones in plain words, and the async face never
blocks its event loop; against a real gateway (no robot: every part unavailable)."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import schemas as S
from gateway.client import (
    AsyncRobot,
    EndpointUnavailable,
    GatewayError,
    GatewayNotFound,
    PayloadError,
    Robot,
    StaleState,
    connect,
    connect_async,
)
from gateway.server import Gateway

from .conftest import ROOT, free_port, locator

# --- a script that forgets `with` -------------------------------------------------------

SYNC = """
    from gateway.client import connect
    robot = connect({loc!r}, timeout=30)
    robot.subscribe("/feedback/joint")
    print("connected", flush=True)
"""
ASYNC = """
    import asyncio
    from gateway.client import connect_async
    async def main():
        robot = await connect_async({loc!r}, timeout=30)
        robot.subscribe("/feedback/joint")
        print("connected", flush=True)
    asyncio.run(main())
"""


@pytest.mark.slow  # starts processes
@pytest.mark.parametrize("script", [SYNC, ASYNC], ids=["sync", "async"])
def test_a_script_that_never_closes_exits(gateway: Gateway, port: int, script: str) -> None:
    # Zenoh's callback threads are not daemons: before the SDK closed its sessions at
    # exit, such a script never ended (killed after 25 s in the report).
    code = textwrap.dedent(script.format(loc=locator(port)))
    with subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    ) as proc:
        assert proc.stdout is not None and proc.stderr is not None
        try:
            assert proc.stdout.readline().strip() == "connected"
            t0 = time.monotonic()
            rc = proc.wait(timeout=20)  # generous for a loaded machine; it hung for ever
            print(f"exited {time.monotonic() - t0:.2f} s after its last line")
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        err = proc.stderr.read()
    assert rc == 0, err


# --- errors in the documented tree, in plain words ---------------------------------------


def test_a_wrong_length_at_the_part_level_is_a_payload_error(robot: Robot) -> None:
    with pytest.raises(PayloadError, match=r"target: move_joint takes 3 values, got 2") as e:
        robot.torso.move_joint([0.1, 0.2])
    assert e.value.field == "target" and e.value.code == "bad_length"
    with pytest.raises(PayloadError, match=r"position: move_joint takes 2 values") as e:
        robot.neck.move_joint([0.1, 0.2, 0.3])
    with pytest.raises(PayloadError) as e:
        robot.left_arm.move_line(["up", 0, 0, 1, 0, 0, 0])
    assert e.value.code == "wrong_type"


def test_target_mode_as_a_number_or_name_as_in_the_cli() -> None:
    goal = Robot._as(S.ChangeSystemMode_Goal, {"target_mode": 1})
    assert goal.target_mode.mode == 1
    assert Robot._as(S.ChangeSystemMode_Goal, {"target_mode": "mapping"}).target_mode.mode == 3
    with pytest.raises(PayloadError, match=r"target_mode\.mode: 7 is not one of 1, 2, 3, 4"):
        Robot._as(S.ChangeSystemMode_Goal, {"target_mode": 7})


def test_not_found_says_where_without_a_rust_source_path() -> None:
    where = locator(free_port())
    with pytest.raises(GatewayNotFound) as e:
        connect(where, timeout=5)
    text = str(e.value)
    assert where in text and "rgw sim" in text
    assert ".rs" not in text and ".cargo" not in text and "Single(" not in text, text


# --- asyncio ------------------------------------------------------------------------------


def test_async_with_subscribe(gateway: Gateway, port: int) -> None:
    async def main() -> tuple[bool, bool]:
        async with connect_async(locator(port)) as robot:
            async with robot.subscribe("/feedback/joint") as s:
                open_inside = not s.closed
            also = await robot.subscribe("/feedback/joint")  # awaiting it still works
            also.close()
            return open_inside, s.closed

    assert asyncio.run(main()) == (True, True)


def _reads(robot: AsyncRobot) -> list[tuple[str, object]]:
    return [
        ("state", lambda: robot.state),
        ("left_hand.state", lambda: robot.left_hand.state),
        ("right_gripper.state", lambda: robot.right_gripper.state),
        ("base.odom", lambda: robot.base.odom),
        ("torso.q", lambda: robot.torso.q),
        ("left_arm.pose", lambda: robot.left_arm.pose),
        ("torso.pose", lambda: robot.torso.pose),
        ("neck.q", lambda: robot.neck.q),
        ("whole_body.q", lambda: robot.whole_body.q),
    ]


class LagProbe:
    """A task that wakes every 5 ms while running: ``worst`` is the longest the event
    loop kept it waiting past its time (s)."""

    def __init__(self) -> None:
        self.worst = 0.0
        self._stop = asyncio.Event()
        self._task: asyncio.Task[None] | None = None

    async def _run(self) -> None:
        while not self._stop.is_set():
            t = time.perf_counter()
            await asyncio.sleep(0.005)
            self.worst = max(self.worst, time.perf_counter() - t - 0.005)

    async def __aenter__(self) -> LagProbe:
        self._task = asyncio.create_task(self._run())
        await asyncio.sleep(0.02)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._stop.set()
        assert self._task is not None
        await self._task


def test_async_properties_never_block_the_loop(gateway: Gateway, port: int) -> None:
    # A gateway without the parts (no robot): each read used to wait 2 s for a first
    # message on the loop's thread (measured 2.00 s). The least of three rounds' worst
    # stall is kept, so that one pause of a loaded machine is not taken for the client's.
    async def main() -> tuple[float, dict[str, str]]:
        async with connect_async(locator(port)) as robot:
            outcome: dict[str, str] = {}
            stalls = []
            for _ in range(3):
                async with LagProbe() as probe:
                    for name, read in _reads(robot):
                        try:
                            read()  # type: ignore[operator]
                            outcome[name] = "value"
                        except GatewayError as e:
                            outcome[name] = type(e).__name__
                        await asyncio.sleep(0.01)
                stalls.append(probe.worst)
            return min(stalls), outcome

    worst, outcome = asyncio.run(main())
    assert worst < 0.05, f"the loop stalled {worst * 1000:.0f} ms"
    # what the reader is told: the part is not there (at once), not a guess
    assert set(outcome.values()) == {EndpointUnavailable.__name__}, outcome


def test_sync_reads_of_an_absent_part_say_so_at_once(robot: Robot) -> None:
    with pytest.raises(EndpointUnavailable, match="/feedback/hand/left is not served"):
        _ = robot.left_hand.state
    with pytest.raises(EndpointUnavailable):
        _ = robot.state
    assert not issubclass(EndpointUnavailable, StaleState)


@pytest.mark.slow  # starts processes
def test_a_folder_named_schemas_in_the_working_directory(tmp_path: Path) -> None:
    # `rgw schema --all --out schemas` makes one; Python looks in the working directory
    # (for -c; a script's own folder otherwise) first, and with the editable install the
    # folder hid the project's `schemas` package: a cryptic "cannot import name ...
    # (unknown location)" from deep inside. The package keeps its name (a rename is a
    # change for every user), so the refusal says what happened and what to do.
    (tmp_path / "schemas").mkdir()
    (tmp_path / "schemas" / "Twist.json").write_text("{}")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run(
        [sys.executable, "-c", "import gateway.client; print('ok')"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    if out.returncode == 0:  # an install where the real package wins (not editable)
        assert out.stdout.strip() == "ok"
        return
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: `import schemas` found"), out.stderr
    assert str(tmp_path / "schemas") in last and "rename that folder" in last


# --- typed generic calls -------------------------------------------------------------------


def test_the_typed_overloads_are_the_catalogs() -> None:
    from gateway.client import typed

    here = ROOT / "gateway" / "client"
    for name, is_async in typed.FILES.items():
        for method in typed.METHODS:
            block, wanted = typed.current(here / name, is_async, method)
            assert block == wanted, f"{name} {method}: run python -m gateway.client.typed"


@pytest.mark.slow  # starts processes
def test_mypy_knows_what_each_name_returns(tmp_path: Path) -> None:
    # the typed example's assert_type lines hold; a wrong use is an error naming the type
    # (both calls returned Any before, so mypy passed anything)
    ok = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "examples/typed_client.py"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert ok.returncode == 0, ok.stdout + ok.stderr
    bad = tmp_path / "bad.py"
    bad.write_text(
        "from gateway.client import connect\n"
        "with connect() as robot:\n"
        '    x: int = robot.call("/control/set_property", {})\n'
        '    y: str = robot.next("/feedback/joint")\n'
    )
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", str(bad)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 1, out.stdout
    assert '"SetProperty_Response", variable has type "int"' in out.stdout
    assert '"JointState", variable has type "str"' in out.stdout


# --- the exception tree -------------------------------------------------------------------


def test_errors_are_grouped_by_what_a_caller_can_do() -> None:
    import gateway.client as c

    groups = {
        c.InputError: {c.CommandError, c.PayloadError},
        c.Refused: {c.ServiceError, c.GoalRejected, c.GoalFailed, c.GoalUnknown},
        c.LinkError: {c.GatewayNotFound, c.GatewayLost, c.StaleState, c.ContractMismatch},
    }
    groups[c.Refused].add(c.EndpointUnavailable)
    for group, members in groups.items():
        assert issubclass(group, c.GatewayError)
        for m in members:
            assert issubclass(m, group), (m, group)
            others = set(groups) - {group}
            assert not any(issubclass(m, o) for o in others), m
    assert issubclass(c.Timeout, TimeoutError) and not issubclass(c.Timeout, c.LinkError)
    assert issubclass(c.InputError, ValueError) and issubclass(c.GatewayLost, ConnectionError)
    # every error the SDK exports is in the one place that documents them
    doc = (ROOT / "docs" / "sdk.md").read_text(encoding="utf-8")
    tree = doc.split("## Exceptions", 1)[1].split("```", 2)[1]
    errors = {n for n in c.__all__ if isinstance(getattr(c, n), type)
              and issubclass(getattr(c, n), c.GatewayError)}  # fmt: skip
    missing = {n for n in errors if n not in tree}
    assert not missing, missing
