"""Talk to robot-gateway with plain zenoh: no project import at all.

    python examples/plain_zenoh.py [tcp/127.0.0.1:7447]

What any language does: query ``_gateway/info``, call a service (a bad request gets
``reply_err`` with ``{code, message, field}``), send an action goal, follow its
feedback, and wait for its result with ``get_result``.

Requests are sent as JSON (``application/json``); the gateway answers a query in the
encoding its selector asks for (``?encoding=json``) or that the request came in, but it
*publishes* in its own encoding, MessagePack by default (``rgw sim``), JSON with
``--encoding json``. So every sample and reply is decoded by the encoding it carries:
``msgpack`` for ``application/msgpack``, ``json`` for ``application/json``.

``msgpack`` (``pip install msgpack``) is the one package beyond zenoh; without it the
example still runs, in JSON alone: queries are answered in JSON, and what the gateway
publishes in MessagePack (the goal's feedback) is skipped, saying so once.
"""

import json
import sys
import threading
import uuid

import zenoh

try:
    import msgpack
except ImportError:  # robot-gateway's base install has no msgpack: JSON alone
    msgpack = None

LOCATOR = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
JSON = zenoh.Encoding("application/json")


def decode(payload: zenoh.ZBytes, encoding: zenoh.Encoding) -> object:
    """A payload by its encoding: MessagePack or JSON."""
    body = payload.to_bytes()
    mime = str(encoding).split(";")[0]
    if mime == "application/msgpack":
        if msgpack is None:
            return None  # not readable here (see the module's docstring)
        return msgpack.unpackb(body)
    if mime == "application/json":
        return json.loads(body)
    raise ValueError(f"unexpected encoding {mime!r}")


def config() -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([LOCATOR]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return c


def query(session: zenoh.Session, key: str, body: object | None = None, timeout: float = 10.0):
    """One query; returns ("ok", payload) or ("err", payload)."""
    payload = json.dumps(body).encode() if body is not None else None
    selector = key if payload is not None else key + "?encoding=json"
    for reply in session.get(
        selector, payload=payload, encoding=JSON if payload else None, timeout=timeout
    ):
        if reply.ok is not None:
            return "ok", decode(reply.ok.payload, reply.ok.encoding)
        return "err", decode(reply.err.payload, reply.err.encoding)
    raise TimeoutError(f"no reply from {key}")


def main() -> None:
    with zenoh.open(config()) as session:
        kind, info = query(session, "_gateway/info")
        print(
            f"gateway {info['version']} (contract {info['contract_version']}), backend "
            f"{info['backend']}, {len(info['endpoints'])} endpoints, publishes "
            f"{info['encoding']}"
        )

        kind, reply = query(session, "mapping_node/set_map_name", {"map_name": "../../etc"})
        print(f"set_map_name('../../etc') -> {kind}: {reply}")

        done = threading.Event()
        goal_id = uuid.uuid4().hex
        action = "supervisor/change_system_mode"

        skipped = threading.Event()

        def on_feedback(sample: zenoh.Sample) -> None:
            msg = decode(sample.payload, sample.encoding)  # MessagePack from `rgw sim`
            if msg is None:
                if not skipped.is_set():
                    skipped.set()
                    print("feedback in MessagePack, not decoded (pip install msgpack)")
                return
            if msg["goal_id"] == goal_id:
                fb = msg["feedback"]
                print(f"feedback {fb['progress']:5.1f} % {fb['status']}")
                if fb["progress"] >= 100.0:
                    done.set()

        sub = session.declare_subscriber(f"{action}/_action/feedback", on_feedback)
        goal = {"target_mode": {"mode": 3, "mode_name": "MAPPING"}, "startup": False}
        kind, reply = query(
            session, f"{action}/_action/send_goal", {"goal_id": goal_id, "goal": goal}
        )
        print(f"send_goal -> accepted={reply['accepted']} {reply['message']}")
        kind, reply = query(
            session, f"{action}/_action/get_result", {"goal_id": goal_id}, timeout=60
        )
        # feedback and result travel apart: the last feedback may come just after
        if not skipped.is_set():
            done.wait(5.0)
        print(f"result: status {reply['status']}, {reply['result']}")
        sub.undeclare()


if __name__ == "__main__":
    main()
