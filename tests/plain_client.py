"""A client with plain zenoh and JSON only (no project import), run as a subprocess.

It performs the steps named on its command line against the gateway and prints one JSON
line per step with what it saw: encodings, replies, errors, feedback.
"""

import json
import sys
import threading
import time
import uuid

import zenoh

LOCATOR, NS = sys.argv[1], sys.argv[2]
JSON = zenoh.Encoding("application/json")


def key(k: str) -> str:
    return f"{NS}/{k}" if NS else k


def conf() -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([LOCATOR]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return c


def q(s, k, body=None, timeout=10.0, raw=None):
    payload = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    sel = key(k) if payload is not None else key(k) + "?encoding=json"
    for r in s.get(sel, payload=payload, encoding=JSON if payload else None, timeout=timeout):
        if r.ok is not None:
            return {"ok": json.loads(r.ok.payload.to_bytes()), "encoding": str(r.ok.encoding)}
        return {"err": json.loads(r.err.payload.to_bytes()), "encoding": str(r.err.encoding)}
    return {"timeout": True}


def out(step, **kw):
    print(json.dumps({"step": step, **kw}), flush=True)


with zenoh.open(conf()) as s:
    deadline = time.monotonic() + 20
    while True:
        info = q(s, "_gateway/info", timeout=1.0)
        if "ok" in info or time.monotonic() > deadline:
            break
    out("info", **info)
    out("bad_request", **q(s, "mapping_node/set_map_name", {"map_name": "a/b"}))
    out("unknown_field", **q(s, "mapping_node/set_map_name", {"map_name": "a", "x": 1}))
    out("malformed", **q(s, "mapping_node/set_map_name", raw=b"{oops"))
    out("unavailable", **q(s, "mapping_node/start_mapping"))

    act = "supervisor/change_system_mode/_action/"
    feedback, status = [], []
    subs = [
        s.declare_subscriber(
            key(act + "feedback"), lambda x: feedback.append(json.loads(x.payload.to_bytes()))
        ),
        s.declare_subscriber(
            key(act + "status"), lambda x: status.append(json.loads(x.payload.to_bytes()))
        ),
    ]
    time.sleep(0.2)  # let the subscriptions reach the gateway before the goal
    out("rejected", **q(s, act + "send_goal", {"goal": {"target_mode": {"mode": 42}}}))
    gid = uuid.uuid4().hex
    out(
        "accepted",
        **q(
            s,
            act + "send_goal",
            {"goal_id": gid, "goal": {"target_mode": {"mode": 1}, "startup": True}},
        ),
    )
    res = q(s, act + "get_result", {"goal_id": gid}, timeout=30)
    # the last feedback and status travel apart from the result: give them a moment

    def seen_end() -> bool:
        fb = any(f["goal_id"] == gid and f["feedback"]["progress"] == 100.0 for f in feedback)
        st = any(s["goal_id"] == gid and s["status"] == 4 for a in status for s in a["status_list"])
        return fb and st

    t = time.monotonic()
    while time.monotonic() - t < 5 and not seen_end():
        time.sleep(0.01)
    mine = [f for f in feedback if f["goal_id"] == gid]
    out(
        "result",
        **res,
        feedback=mine,
        statuses=sorted(
            {st["status"] for a in status for st in a["status_list"] if st["goal_id"] == gid}
        ),
    )
    out("result_again", **q(s, act + "get_result", {"goal_id": gid}))
    out("cancel_terminated", **q(s, act + "cancel_goal", {"goal_id": gid}))
    out("cancel_unknown", **q(s, act + "cancel_goal", {"goal_id": uuid.uuid4().hex}))
    gid2 = uuid.uuid4().hex
    q(s, act + "send_goal", {"goal_id": gid2, "goal": {"target_mode": {"mode": 3}}})
    out("cancel", **q(s, act + "cancel_goal", {"goal_id": gid2}))
    out("canceled_result", **q(s, act + "get_result", {"goal_id": gid2}, timeout=30))
    events = []
    ev_sub = s.declare_subscriber(
        key("_gateway/events"), lambda x: events.append(json.loads(x.payload.to_bytes()))
    )
    time.sleep(0.2)
    s.put(key("control/cmd_vel"), json.dumps({"linear": {"x": 5.0}}).encode(), encoding=JSON)
    t = time.monotonic()
    while not events and time.monotonic() - t < 5:
        time.sleep(0.01)
    out("event", events=events)
    threading.Event().wait(0)
