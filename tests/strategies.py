"""Hypothesis strategies for every type of the interface.

Types without command rules are generated from their msgspec type information; command
types (those with a ``__post_init__``) have strategies of valid values written out here,
so the round-trip property covers what a client may really send.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec
from hypothesis import strategies as st

import schemas as S

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
u32 = st.integers(0, 2**32 - 1)


def from_info(info: Any) -> st.SearchStrategy[Any]:
    mi = msgspec.inspect
    if isinstance(info, mi.StructType):
        fields = {f.name: from_info(f.type) for f in info.fields}
        return st.fixed_dictionaries(fields).map(lambda d: info.cls(**d))
    if isinstance(info, mi.ListType):
        return st.lists(from_info(info.item_type), max_size=6)
    if isinstance(info, mi.FloatType):
        return finite
    if isinstance(info, mi.BoolType):
        return st.booleans()
    if isinstance(info, mi.IntType):
        # The field's own range where it has one (an int32 stamp may be negative).
        lo = info.ge if info.ge is not None else 0
        hi = info.le if info.le is not None else 2**31 - 1
        if info.lt is not None:
            hi = info.lt - 1
        return st.integers(lo, hi)
    if isinstance(info, mi.StrType):
        return st.text(max_size=12)
    if isinstance(info, mi.BytesType):
        return st.binary(max_size=64)
    if isinstance(info, mi.LiteralType):
        return st.sampled_from(info.values)
    if isinstance(info, (mi.AnyType, mi.RawType)):
        return st.none()
    raise TypeError(f"no strategy for {info!r}")


def unit_quat() -> st.SearchStrategy[list[float]]:
    v = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: math.sqrt(sum(c * c for c in q)) > 0.1
    )
    return v.map(lambda q: [c / math.sqrt(sum(x * x for x in q)) for c in q])


def header() -> st.SearchStrategy[S.Header]:
    return from_info(msgspec.inspect.type_info(S.Header))


angle = st.floats(-math.pi, math.pi)
pct = st.floats(0, 100)
map_name = st.from_regex(r"[A-Za-z0-9_]{1,64}", fullmatch=True)


def planar_pose() -> st.SearchStrategy[S.Pose]:
    return st.builds(
        lambda x, y, yaw: S.Pose(
            position=S.Point(x=x, y=y, z=0.0),
            orientation=S.Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        ),
        st.floats(-50, 50),
        st.floats(-50, 50),
        angle,
    )


@st.composite
def move_goal(draw: st.DrawFn) -> S.MoveRobot_Goal:
    t = draw(st.sampled_from(S.MOVE_TYPES))
    groups = {"MoveLine": list(S.LINE_LENGTHS), "StartEEPoseStreaming": list(S.EE_STREAM_LENGTHS)}
    g = draw(st.sampled_from(groups.get(t, list(S.GROUP_NAMES))))
    target: list[float] = []
    if t == "MoveJoint":
        target = draw(
            st.lists(angle, min_size=len(S.MOTION_GROUPS[g]), max_size=len(S.MOTION_GROUPS[g]))
        )
    elif t == "MoveLine":
        if g == "Torso":
            target = draw(st.lists(st.floats(-2, 2), min_size=3, max_size=3))
        else:
            for _ in range(S.LINE_LENGTHS[g] // 7):
                p = draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))
                q = draw(unit_quat())
                target += [*p, q[3], q[0], q[1], q[2]]
    return S.MoveRobot_Goal(type=t, motion_group=g, target=target)


@st.composite
def property_request(draw: st.DrawFn) -> S.SetProperty_Request:
    t = draw(st.sampled_from(S.PROPERTY_TYPES))
    if t in ("SpeedRatio", "SafeLevel"):
        lo = 0.01 if t == "SpeedRatio" else 0.1
        v = repr(draw(st.floats(lo, 1.0)))
    elif t in ("TcpPrimary", "TcpSecondary"):
        p = draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))
        v = ", ".join(repr(x) for x in p + draw(unit_quat()))
    elif t == "ClearError":
        v = ""
    elif t in ("EnableDrag", "EnableSleep"):
        v = draw(st.sampled_from(["0", "1"]))
    elif t == "SwitchRunMode":
        v = draw(st.sampled_from(["0", "1", "2", "3"]))
    elif t in ("JointStiffness", "JointDamping"):
        n = draw(st.sampled_from([1, 14]))
        v = ", ".join(repr(x) for x in draw(st.lists(st.floats(0, 1000), min_size=n, max_size=n)))
    else:
        v = repr(draw(st.floats(0, 1000)))
    return S.SetProperty_Request(property_type=t, value=v)


@st.composite
def hand_command(draw: st.DrawFn) -> S.HandCommand:
    names = draw(st.lists(st.sampled_from(S.HAND_JOINTS), min_size=1, max_size=6, unique=True))
    spelled = [draw(st.sampled_from([n, n.replace(" ", ""), n.lower()])) for n in names]
    mode = draw(st.sampled_from([0, 1, 2]))
    lo = 0.0 if mode == 0 else -100.0
    vals = draw(st.lists(st.floats(lo, 100), min_size=len(names), max_size=len(names)))
    return S.HandCommand(header=draw(header()), name=spelled, mode=mode, value=vals)


@st.composite
def joint_command(draw: st.DrawFn) -> S.JointPositionCommand:
    names = draw(st.lists(st.sampled_from(S.JOINT_NAMES), min_size=1, max_size=20, unique=True))
    pos = draw(st.lists(angle, min_size=len(names), max_size=len(names)))
    return S.JointPositionCommand(header=draw(header()), name=names, position=pos)


def goal_id() -> st.SearchStrategy[str]:
    return st.from_regex(r"[0-9a-f]{32}", fullmatch=True)


COMMAND_STRATEGIES: dict[type, st.SearchStrategy[Any]] = {
    S.JointPositionCommand: joint_command(),
    S.MoveRobot_Goal: move_goal(),
    S.SetProperty_Request: property_request(),
    S.StreamingCommand: st.builds(
        lambda rid, fin, n, xs: S.StreamingCommand(
            request_id=rid, streaming_finished=fin, position=xs[:n]
        ),
        st.integers(1, 2**63 - 1),
        st.booleans(),
        st.sampled_from(S.STREAM_LENGTHS),
        st.lists(finite, min_size=20, max_size=20),
    ),
    S.HandCommand: hand_command(),
    S.GripperCommand: st.builds(
        lambda h, p: S.GripperCommand(header=h, position=[p]), header(), pct
    ),
    S.VelocityCommand: st.builds(
        lambda x, z: S.VelocityCommand(linear=S.Vector3(x=x), angular=S.Vector3(z=z)),
        st.floats(-1, 1),
        st.floats(-1, 1),
    ),
    S.OmniChassisCommand: st.builds(
        lambda h, p, s: S.OmniChassisCommand(header=h, position=p, speed=s),
        header(),
        st.lists(st.floats(-math.pi / 2, math.pi / 2), min_size=4, max_size=4),
        st.lists(st.floats(-1, 1), min_size=4, max_size=4),
    ),
    S.NavGoal: st.builds(
        lambda p, f: S.NavGoal(header=S.Header(frame_id=f), pose=p),
        planar_pose(),
        st.sampled_from(["", "map"]),
    ),
    S.RelativeGoal: st.builds(lambda p: S.RelativeGoal(pose=p), planar_pose()),
    S.SetMapName_Request: st.builds(S.SetMapName_Request, map_name=map_name),
    S.LoadMap_Request: st.builds(S.LoadMap_Request, map_name=map_name),
    S.DeleteMap_Request: st.builds(S.DeleteMap_Request, map_name=map_name),
    S.SetPose_Request: st.builds(
        lambda p, c: S.SetPose_Request(pose=S.PoseWithCovariance(pose=p, covariance=c)),
        planar_pose(),
        # a covariance is symmetric positive semi-definite: variances on the diagonal
        st.lists(st.floats(0, 10), min_size=6, max_size=6).map(
            lambda v: [v[i // 6] if i % 7 == 0 else 0.0 for i in range(36)]
        ),
    ),
    S.ChangeSystemMode_Goal: st.builds(
        lambda m, s: S.ChangeSystemMode_Goal(target_mode=S.SystemMode.of(m), startup=s),
        st.sampled_from(S.TARGET_MODES),
        st.booleans(),
    ),
    S.CancelGoalRequest: st.builds(S.CancelGoalRequest, goal_id=st.one_of(st.just(""), goal_id())),
    S.GetResultRequest: st.builds(S.GetResultRequest, goal_id=goal_id()),
}


def strategy_for(t: type) -> st.SearchStrategy[Any]:
    if t in COMMAND_STRATEGIES:
        return COMMAND_STRATEGIES[t]
    if hasattr(t, "__post_init__"):
        raise KeyError(f"{t.__name__} has command rules but no strategy in tests/strategies.py")
    return from_info(msgspec.inspect.type_info(t))
