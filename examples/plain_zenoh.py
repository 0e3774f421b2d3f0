"""Talk to robot-gateway with plain zenoh and JSON: no project import at all.

    python examples/plain_zenoh.py [tcp/127.0.0.1:7447]

What any language does: query ``_gateway/info``, call a service (a bad request gets
``reply_err`` with ``{code, message, field}``), send an action goal, follow its
feedback, and wait for its result with ``get_result``.
"""

import json
import sys
import threading
import uuid

import zenoh

LOCATOR = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
JSON = zenoh.Encoding("application/json")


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
            return "ok", json.loads(reply.ok.payload.to_bytes())
        return "err", json.loads(reply.err.payload.to_bytes())
    raise TimeoutError(f"no reply from {key}")


def main() -> None:
    with zenoh.open(config()) as session:
        kind, info = query(session, "_gateway/info")
        print(
            f"gateway {info['version']} (contract {info['contract_version']}), backend "
            f"{info['backend']}, {len(info['endpoints'])} endpoints"
        )

        kind, reply = query(session, "mapping_node/set_map_name", {"map_name": "../../etc"})
        print(f"set_map_name('../../etc') -> {kind}: {reply}")

        done = threading.Event()
        goal_id = uuid.uuid4().hex
        action = "supervisor/change_system_mode"

        def on_feedback(sample: zenoh.Sample) -> None:
            msg = json.loads(sample.payload.to_bytes())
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
        done.wait(5.0)
        print(f"result: status {reply['status']}, {reply['result']}")
        sub.undeclare()


if __name__ == "__main__":
    main()
