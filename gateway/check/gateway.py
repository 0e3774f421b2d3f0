"""The gateway itself: ``_gateway/info``, the catalog it serves, input limits, events,
and the action protocol's ids and status codes (WIRE.md)."""

from __future__ import annotations

import uuid

from schemas import ENDPOINTS, served
from schemas.protocol import CANCEL_UNKNOWN_GOAL, CONTRACT_VERSION

from .context import Context
from .registry import CheckFailed, check

WIRE = "WIRE.md"
MOVE = "/control/move_robot"
#: one byte over the 64 KiB that commands, requests and goals may have (WIRE.md Limits)
OVERSIZE = 64 * 1024 + 1


@check("gateway.info", f"{WIRE} Keys (_gateway/info)")
def info(ctx: Context) -> str:
    """_gateway/info answers with this contract's major version, a names profile and
    the namespace asked for."""
    i = ctx.info
    major = (i.contract_version or "0").split(".")[0]
    if major != CONTRACT_VERSION.split(".")[0]:
        raise CheckFailed(f"contract {i.contract_version}, this suite speaks {CONTRACT_VERSION}")
    if i.names not in ("sim", "plain"):
        raise CheckFailed(f"names profile {i.names!r} is neither sim nor plain (ruling 9)")
    if i.namespace != ctx.robot.node.namespace:
        raise CheckFailed(f"namespace {i.namespace!r}, asked for {ctx.robot.node.namespace!r}")
    ro = ", read-only" if i.read_only else ""
    return (
        f"{i.name} {i.version}, contract {i.contract_version}, backend {i.backend}, "
        f"names {i.names}, clock {i.clock}{ro}"
    )


@check("gateway.catalog", "ruling 9; the catalog (every endpoint of the document)")
def catalog(ctx: Context) -> str:
    """_gateway/info lists every endpoint of the document, under the names of its
    profile, with the document's kind and type."""
    listed = {e.name: e for e in ctx.info.endpoints}
    missing, wrong = [], []
    for name, e in served(ctx.info.names):  # type: ignore[arg-type]
        got = listed.get(name)
        if got is None:
            missing.append(name)
        elif got.kind != e.kind or got.type != e.type or (got.plain_name or name) != e.name:
            wrong.append(f"{name} ({got.kind} {got.type} for {got.plain_name})")
    if missing or wrong:
        raise CheckFailed(
            "; ".join(
                x
                for x in (
                    f"missing: {', '.join(missing[:6])}" if missing else "",
                    f"not as the document: {', '.join(wrong[:4])}" if wrong else "",
                )
                if x
            )
        )
    up = sum(e.available for e in ctx.info.endpoints)
    return f"{len(ENDPOINTS)} endpoints of the document listed, {up} available"


@check("gateway.size_first", f"{WIRE} Limits (size first)")
def size_first(ctx: Context) -> str:
    """An input over 64 KiB is refused by its length (too_large) before it is decoded,
    on a command topic, a service and an action, and nothing moves."""
    junk = b"{" * OVERSIZE  # malformed too: only a length check gives too_large
    with ctx.still("oversized inputs"):
        ev = ctx.put_raw("/control/joint_position", junk)
        a = ctx.call_raw("/control/set_property", junk)
        g = ctx.goal_raw(MOVE, b"[" + b"0," * (OVERSIZE // 2) + b"0]")
    got = {
        "command": ev.code,
        "service": a.code(),
        "goal": "too_large" if isinstance(g.ok, dict) and g.ok.get("accepted") is False else "",
    }
    if isinstance(g.ok, dict) and "bytes" not in str(g.ok.get("message", "")):
        got["goal"] = f"refused without naming the size: {g.ok.get('message')!r}"
    if isinstance(g.err, dict):
        got["goal"] = g.code()
    bad = {k: v for k, v in got.items() if v != "too_large"}
    if bad:
        raise CheckFailed(f"not refused by length (too_large): {bad}")
    return f"{OVERSIZE} bytes refused by length on a command, a service and a goal"


@check("gateway.events", f"{WIRE} Errors (events name the field and the rule)")
def events(ctx: Context) -> str:
    """A refused command gets one _gateway/events record: level error, source the
    served name, the code, the field, and a message that starts with the field."""
    ev = ctx.put_raw("/control/cmd_vel", b'{"linear": {"x": 4.0}}')
    problems = []
    if ev.source != ctx.served("/control/cmd_vel"):
        problems.append(f"source {ev.source!r}")
    if ev.level != "error":
        problems.append(f"level {ev.level!r}")
    if ev.code != "out_of_range" or ev.field != "linear.x":
        problems.append(f"code {ev.code!r} field {ev.field!r} (out_of_range, linear.x expected)")
    if not ev.message.startswith("linear.x"):
        problems.append(f"message {ev.message!r} does not start with the field")
    if problems:
        raise CheckFailed("; ".join(problems))
    return f"{ev.source}: [{ev.code}] {ev.message}"


@check("gateway.goal_refused", f"{WIRE} Actions (send_goal)")
def goal_refused(ctx: Context) -> str:
    """A refused goal answers accepted: false, echoes the goal_id sent, and gives the
    code and field of the rule it breaks."""
    gid = uuid.uuid4().hex
    with ctx.still("a refused goal"):
        a = ctx.goal_raw(
            MOVE, b'{"type": "MoveJoint", "motion_group": "Primary", "target": [0]}', gid
        )
    r = a.ok if isinstance(a.ok, dict) else {}
    if r.get("accepted") is not False:
        raise CheckFailed(f"a 1-value MoveJoint on Primary got {a.ok or a.err}")
    if r.get("goal_id") != gid:
        raise CheckFailed(f"goal_id {r.get('goal_id')!r} is not the one sent ({gid})")
    if r.get("code") != "bad_length" or r.get("field") != "target":
        raise CheckFailed(f"code {r.get('code')!r} field {r.get('field')!r} (bad_length, target)")
    return f"[{r['code']}] {r.get('message')}"


@check("gateway.goal_id", f"{WIRE} Actions (goal_id: 32 lowercase hex)")
def goal_id(ctx: Context) -> str:
    """A goal_id that is not 32 lowercase hex characters is refused naming goal_id."""
    with ctx.still("a goal with a bad goal_id"):
        a = ctx.goal_raw(MOVE, b'{"type": "StopMove", "motion_group": "WholeBody"}', "XYZ")
    r = a.ok if isinstance(a.ok, dict) else (a.err if isinstance(a.err, dict) else {})
    if r.get("accepted") is True or r.get("field") != "goal_id":
        raise CheckFailed(f"goal_id 'XYZ' got {a.ok or a.err}")
    return f"[{r.get('code')}] {r.get('message')}"


@check("gateway.cancel_unknown", f"{WIRE} Actions (cancel_goal return codes)")
def cancel_unknown(ctx: Context) -> str:
    """Cancelling a goal the server does not know answers return_code 2 (unknown goal)."""
    a = ctx.cancel_raw(MOVE, uuid.uuid4().hex)
    rc = a.ok.get("return_code") if isinstance(a.ok, dict) else None
    if rc != CANCEL_UNKNOWN_GOAL:
        raise CheckFailed(f"return_code {rc!r} ({a.ok or a.err}); 2 expected")
    return "return_code 2"


@check("gateway.result_unknown", f"{WIRE} Errors (unknown_goal)")
def result_unknown(ctx: Context) -> str:
    """get_result for a goal id the server does not know is refused with unknown_goal."""
    body = b'{"goal_id": "' + uuid.uuid4().hex.encode() + b'"}'
    a = ctx.ask(f"{ctx.key(MOVE)}/_action/get_result", body)
    if a.code() != "unknown_goal":
        raise CheckFailed(f"got {a.ok or a.err}; unknown_goal expected")
    return f"[unknown_goal] {a.err.get('message')}"
