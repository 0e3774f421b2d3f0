"""The SDK as users drive it: Robot and AsyncRobot alike, cancelling (Ctrl-C, a cancelled
task, leaving a ``with``), subscriptions like zenoh's, and the typed parts, against a
real gateway on the simulated robot."""

from __future__ import annotations

import asyncio
import inspect
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import schemas as S
from backends.sim import SimBackend
from gateway.client import (
    AsyncGoal,
    AsyncMotion,
    AsyncNavigation,
    AsyncReach,
    AsyncRobot,
    AsyncStream,
    AsyncSubscription,
    GatewayError,
    GoalFailed,
    Motion,
    Navigation,
    Reach,
    Robot,
    Stream,
    Subscription,
    Timeout,
    aparts,
    connect,
    connect_async,
    goals,
    parts,
)
from gateway.server import Gateway
from gateway.transport import CODEC

from .conftest import ROOT, free_port, locator, wait_until
from .sim_helpers import move, prop

MOVE = "/control/move_robot"
SLOW_TORSO = {"type": "MoveJoint", "motion_group": "Torso", "target": [0.25, -0.5, 0.25]}
HOME_TORSO = {"type": "MoveJoint", "motion_group": "Torso", "target": [0.0, 0.0, 0.0]}


def slow_from_home(robot: Robot) -> None:
    """The torso at home, then SpeedRatio 0.05: SLOW_TORSO is a motion of several seconds
    whatever an earlier test left (one that failed may have left the torso at its
    target, and the next goal there would end at once)."""
    robot.stop()
    assert prop(robot, "SpeedRatio", "1").success
    assert robot.action(MOVE, HOME_TORSO, timeout=60).result.success
    prop(robot, "SpeedRatio", "0.05")


# --- parity ---------------------------------------------------------------------------

PAIRS = [
    (Robot, AsyncRobot),
    (goals.Goal, AsyncGoal),
    (Motion, AsyncMotion),
    (Reach, AsyncReach),
    (Stream, AsyncStream),
    (Subscription, AsyncSubscription),
    (parts.Group, aparts.AsyncGroup),
    (parts.Arm, aparts.AsyncArm),
    (parts.Torso, aparts.AsyncTorso),
    (parts.Joints, aparts.AsyncJoints),
    (parts.Hand, aparts.AsyncHand),
    (parts.Gripper, aparts.AsyncGripper),
    (parts.Base, aparts.AsyncBase),
    (Navigation, AsyncNavigation),
]
#: Methods that never wait, sync in both faces.
LOCAL = {"resolve", "available", "done", "try_recv", "latest", "stream", "close"}
#: AsyncRobot's methods that return at once something both awaitable and an async
#: context manager (``async with robot.subscribe(name) as s`` and ``await`` alike).
DECLARING = {"subscribe", "events"}


def _public(cls: type) -> dict[str, Any]:
    return {
        n: v
        for n, v in inspect.getmembers(cls)
        if not n.startswith("_") and (callable(v) or isinstance(v, property))
    }


@pytest.mark.parametrize(("sync", "aio"), PAIRS, ids=lambda c: c.__name__)
def test_sync_and_async_faces_have_the_same_methods(sync: type, aio: type) -> None:
    s, a = _public(sync), _public(aio)
    sm = {n for n, v in s.items() if not isinstance(v, property)}
    am = {n for n, v in a.items() if not isinstance(v, property)}
    assert sm == am, f"only sync: {sm - am}, only async: {am - sm}"
    # what the sync face reads as a property, the async one does too (not awaited)
    assert {n for n in s if n not in sm} <= {n for n in a if n not in am}
    for name, fn in s.items():
        if isinstance(fn, property):
            continue
        afn = a[name]
        assert list(inspect.signature(fn).parameters) == list(inspect.signature(afn).parameters), (
            name
        )
        if name in LOCAL and sync is not Robot:
            continue
        if name in ("resolve", "available") or (name in DECLARING and sync is Robot):
            assert not inspect.iscoroutinefunction(afn), name
        elif name == "stream" and sync is Robot:
            assert inspect.isasyncgenfunction(afn), name
        elif name not in LOCAL:
            assert inspect.iscoroutinefunction(afn), f"{aio.__name__}.{name} is not async"


def test_robot_and_async_robot_have_the_same_parts(robot: Robot) -> None:
    sync_parts = {n for n, v in vars(robot).items() if isinstance(v, tuple(c for c, _ in PAIRS))}
    arobot = AsyncRobot(robot)
    async_parts = {n for n, v in vars(arobot).items() if isinstance(v, tuple(a for _, a in PAIRS))}
    assert sync_parts == async_parts and {"left_arm", "neck", "base", "right_gripper"} <= sync_parts
    for name in sync_parts:
        aio = next(a for s, a in PAIRS if type(getattr(robot, name)) is s)
        assert type(getattr(arobot, name)) is aio, name


def test_connect_and_connect_async_take_the_same_arguments() -> None:
    assert list(inspect.signature(connect).parameters) == list(
        inspect.signature(connect_async).parameters
    )


# --- a simulated robot at real time -----------------------------------------------------


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimBackend, str]]:
    port = free_port()
    b = SimBackend(speed=1.0)
    gw = Gateway(b, listen=[locator(port)], state_dir=tmp_path_factory.mktemp("sdk"))
    try:
        yield b, locator(port)
    finally:
        gw.close()


@pytest.fixture
def robot(sim: tuple[SimBackend, str]) -> Iterator[Robot]:
    with connect(sim[1], timeout=20) as r:
        move(r, "StopMove", "WholeBody")
        prop(r, "SpeedRatio", "1")
        yield r


def _statuses(robot: Robot) -> Subscription:
    """The raw status array of move_robot, as any Zenoh client sees it."""
    s = Subscription()
    key = f"{robot.resolve(MOVE)[0].lstrip('/')}/_action/status"

    def on(sample: Any) -> None:
        s._on(CODEC.decode(sample.payload.to_bytes(), S.GoalStatusArray, "msgpack"))

    s.sub = robot.node.session.declare_subscriber(key, on)
    return s


def _running(statuses: Subscription) -> str:
    """The id of the goal that executes now (its status came before or comes)."""

    def executing() -> str | None:
        arr = statuses.latest()
        ids = [g.goal_id for g in arr.status_list if g.status == 2] if arr else []
        return ids[0] if ids else None

    assert wait_until(executing, 10)
    goal_id = executing()
    assert goal_id is not None
    return goal_id


def _final(
    statuses: Subscription, goal_id: str, timeout: float = 10.0, robot: Robot | None = None
) -> int:
    """The goal's terminal status as the status topic says it; with ``robot``, where no
    terminal status came in ``timeout`` (the array is published on change, and a
    loaded machine may drop one), as its get_result says (held until the goal ends)."""

    def ended(a: S.GoalStatusArray) -> bool:
        return any(g.goal_id == goal_id and g.status in S.TERMINAL for g in a.status_list)

    if not wait_until(lambda: (a := statuses.latest()) is not None and ended(a), timeout):
        assert robot is not None, f"no terminal status of {goal_id} in {timeout} s"
        key = f"{robot.resolve(MOVE)[0].lstrip('/')}/_action/get_result"
        body = CODEC.encode(S.GetResultRequest(goal_id=goal_id), "msgpack")
        reply = next(iter(robot.node.session.get(key, payload=body, timeout=60.0)))
        assert reply.ok is not None, reply
        res = CODEC.decode(reply.ok.payload.to_bytes(), S.GetResultResponse, "msgpack")
        return res.status
    arr = statuses.latest()
    return next(g.status for g in arr.status_list if g.goal_id == goal_id)


def test_ctrl_c_in_a_sync_action_cancels_the_goal(robot: Robot, sim: Any) -> None:
    slow_from_home(robot)  # a motion of several seconds
    statuses = _statuses(robot)
    script = textwrap.dedent(f"""
        import sys
        from gateway.client import connect
        with connect({sim[1]!r}) as robot:
            try:
                robot.action("{MOVE}", {SLOW_TORSO!r},
                             on_feedback=lambda f: print("running", flush=True))
            except KeyboardInterrupt:
                print("interrupted", flush=True)
                sys.exit(3)
    """)
    proc = subprocess.Popen(
        [sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "running"
        goal_id = _running(statuses)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 3  # a busy machine: the cancel crosses first
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        assert proc.stdout is not None
        proc.stdout.close()
    assert _final(statuses, goal_id) == S.STATUS_CANCELED
    statuses.close()


def test_cancelling_the_awaiting_task_cancels_the_goal(robot: Robot, sim: Any) -> None:
    slow_from_home(robot)
    statuses = _statuses(robot)

    async def main() -> str:
        async with connect_async(sim[1]) as arobot:
            task = asyncio.create_task(arobot.action(MOVE, SLOW_TORSO))
            goal_id = await asyncio.to_thread(_running, statuses)
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
            return goal_id

    goal_id = asyncio.run(main())
    assert _final(statuses, goal_id, robot=robot) == S.STATUS_CANCELED
    statuses.close()


def test_cancelling_the_task_while_its_goal_is_sent_cancels_the_goal(
    robot: Robot, sim: Any
) -> None:
    """The task is cancelled before the goal's acceptance came back: the goal that was on
    its way is cancelled once accepted, not left running with nobody to cancel it."""
    slow_from_home(robot)
    statuses = _statuses(robot)
    before = {g.goal_id for g in a.status_list} if (a := statuses.latest()) else set()

    async def main() -> None:
        async with connect_async(sim[1]) as arobot:
            task = asyncio.create_task(arobot.action(MOVE, SLOW_TORSO))
            await asyncio.sleep(0)  # the task runs until it waits for the acceptance
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task

    asyncio.run(main())

    def new_goal() -> str | None:
        a = statuses.latest()
        ids = [g.goal_id for g in a.status_list if g.goal_id not in before] if a else []
        return ids[0] if ids else None

    assert wait_until(new_goal, 10), "the goal was never sent"
    goal_id = new_goal()
    assert goal_id is not None
    assert _final(statuses, goal_id, timeout=60, robot=robot) == S.STATUS_CANCELED
    statuses.close()


def test_leaving_a_goal_handle_cancels_it(robot: Robot) -> None:
    slow_from_home(robot)
    with robot.send_goal(MOVE, SLOW_TORSO) as g:
        assert wait_until(lambda: g.status == S.STATUS_EXECUTING, 10)
    assert g.result(timeout=10).status == S.STATUS_CANCELED
    with robot.torso.move_joint(SLOW_TORSO["target"]) as m:
        assert m.wait(0.2) is False
    with pytest.raises(GoalFailed) as exc:
        m.result(timeout=10)
    assert exc.value.code == "canceled" and exc.value.status == S.STATUS_CANCELED


def test_subscription_is_iterable_with_recv_and_try_recv(robot: Robot) -> None:
    with robot.subscribe("/feedback/joint", keep=5) as joints:
        first = joints.recv(timeout=5)
        assert len(first.position) == 20
        assert wait_until(lambda: len(joints._fifo) == 5, 5)  # full: the oldest go
        taken = [joints.try_recv() for _ in range(6)]
        assert all(m is not None for m in taken[:5]) and taken[5] is None
        got = []
        for msg in joints:
            got.append(msg)
            if len(got) == 3:
                break
        assert len(got) == 3
    # closed: what was queued can still be taken (a loaded machine queues some), then
    # nothing comes any more
    left = [joints.try_recv() for _ in range(6)]
    assert None in left
    with pytest.raises(GatewayError, match="closed"):
        joints.recv(timeout=1)
    assert list(joints) == []
    with robot.subscribe("/feedback/joint") as j, pytest.raises(Timeout):
        j.wait(0.2, where=lambda m: False)


def test_async_subscription(sim: Any) -> None:
    async def main() -> tuple[int, bool, int]:
        async with connect_async(sim[1]) as robot:
            async with await robot.subscribe("/feedback/joint", keep=3) as joints:
                msg = await joints.recv(timeout=5)
                n = 0
                async for _ in joints:
                    n += 1
                    if n == 4:
                        break
                assert robot.state.q.shape == (20,)  # connect_async waited for the state
            return len(msg.position), joints.closed, n

    assert asyncio.run(main()) == (20, True, 4)


# --- the typed parts ---------------------------------------------------------------------


def test_parts_move_the_robot(robot: Robot) -> None:
    st = robot.state
    assert st.q.shape == (20,) and st.status in S.SERVER_STATUS and st.age < 0.5
    assert robot.torso.move_joint([0.05, -0.1, 0.05]).result(timeout=30).success
    assert np.allclose(robot.torso.q, [0.05, -0.1, 0.05], atol=2e-3)

    pose = robot.left_arm.pose
    pose[2] += 0.03
    res = robot.left_arm.move_line(pose).result(timeout=30)
    assert res.success and res.request_id > 0
    assert np.allclose(robot.left_arm.pose[:3], pose[:3], atol=3e-3)

    far = [2.0, 0.3, 1.2, 1.0, 0.0, 0.0, 0.0]
    with pytest.raises(GoalFailed) as exc:
        robot.left_arm.move_line(far).result(timeout=30)
    assert exc.value.code == "aborted" and not exc.value.result.success

    reach = robot.neck.move_joint([0.3, -0.1])
    assert reach.wait(timeout=20) and reach.reached
    assert np.allclose(robot.neck.q, [0.3, -0.1], atol=0.01)
    assert robot.waist.move_joint([0.1]).result(timeout=20)[0] == pytest.approx(0.1, abs=0.01)

    with pytest.raises(ValueError, match="takes 7 values"):
        robot.left_arm.move_joint([0.0, 0.1])
    with pytest.raises(ValueError, match=r"target\[0\]"):
        robot.torso.move_joint([9.0, 0.0, 0.0])
    robot.neck.move_joint([0.0, 0.0]).wait(20)
    robot.waist.move_joint([0.0]).wait(20)
    move(robot, "MoveJoint", "Torso", [0.0, 0.0, 0.0])


def test_stream_opens_feeds_and_closes(robot: Robot) -> None:
    base = robot.right_arm.q
    with robot.right_arm.stream() as s:
        assert s.request_id > 0
        for k in range(50):
            x = base.copy()
            x[0] += 0.1 * k / 49
            s.send(x)
            time.sleep(0.01)
    assert s.request_id == 0  # ended with streaming_finished
    assert wait_until(lambda: abs(robot.right_arm.q[0] - (base[0] + 0.1)) < 0.01, 10)
    with pytest.raises(ValueError, match="not open"):
        s.send(base)


def test_hand_closes_and_opens(robot: Robot) -> None:
    closing = robot.left_hand.set({"INDEX MCP": 60, "middle mcp": 60})
    assert closing.wait(timeout=20) and closing.reached
    assert closing.position is not None and np.all(closing.position > 57)
    assert robot.left_hand.open().wait(timeout=20)


def test_base_drives(robot: Robot) -> None:
    x0 = robot.base.odom.pose.pose.position.x
    deadline = time.monotonic() + 30  # the simulation may run slower than real time here
    while robot.base.odom.pose.pose.position.x < x0 + 0.1 and time.monotonic() < deadline:
        robot.base.drive(0.3, 0.0, duration=0.5)  # then it stops
    assert robot.base.odom.pose.pose.position.x > x0 + 0.1


def test_async_parts(sim: Any) -> None:
    async def main() -> tuple[bool, bool]:
        async with connect_async(sim[1]) as robot:
            await robot.stop()
            motion = await robot.torso.move_joint([0.02, -0.04, 0.02])
            res = await motion
            reach = await robot.neck.move_joint([0.1, 0.0])
            ok = await reach.wait(timeout=20)
            await (await robot.neck.move_joint([0.0, 0.0])).wait(20)
            await (await robot.torso.move_joint([0.0, 0.0, 0.0])).result(timeout=30)
            return res.success, ok

    assert asyncio.run(main()) == (True, True)


def test_closing_the_client_ends_what_waits(sim: Any) -> None:
    robot = connect(sim[1])
    prop(robot, "SpeedRatio", "0.05")
    goal = robot.send_goal(MOVE, SLOW_TORSO)
    box: list[BaseException] = []

    def wait() -> None:
        try:
            goal.result(timeout=None)
        except GatewayError as e:
            box.append(e)

    t = threading.Thread(target=wait)
    t.start()
    with connect(sim[1]) as other:
        assert wait_until(lambda: goal.status == S.STATUS_EXECUTING, 10)
        robot.close()
        t.join(5)
        assert not t.is_alive() and box and box[0].code == "closed"
        other.stop()


@pytest.mark.slow
def test_gripper_closes_and_opens(tmp_path: Path) -> None:
    port = free_port()
    gw = Gateway(
        SimBackend(speed=1.0, end_effector="grippers"), listen=[locator(port)], state_dir=tmp_path
    )
    try:
        with connect(locator(port), timeout=20) as robot:
            closing = robot.right_gripper.set(70)
            assert closing.wait(timeout=20) and closing.reached
            assert robot.right_gripper.state.position[0] == pytest.approx(70, abs=2.5)
            assert robot.right_gripper.open().wait(timeout=20)
            assert robot.right_gripper.state.position[0] < 3
    finally:
        gw.close()
