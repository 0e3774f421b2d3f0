"""Write a secure deployment's Zenoh configuration: TLS, user/password and roles.

    python examples/secure/make_config.py OUT_DIR [--port 7447] [--namespace r1]
        [--certs DIR | --make-certs]

Writes into ``OUT_DIR``:

* ``gateway.json5`` for ``rgw sim|serve --zenoh-config``: a TLS-only listener on
  127.0.0.1, ``usrpwd`` authentication against ``users.txt``, and Zenoh access control
  with three roles (default: deny);
* ``viewer.json5``, ``operator.json5`` for clients (``--zenoh-config`` of ``rgw``, or
  ``connect(..., config_file=...)``), each with its own user and the CA to trust;
* ``users.txt``, the gateway's ``user:password`` dictionary, with fresh random
  passwords (mode 0600);
* with ``--make-certs``: a throw-away CA and a server certificate in ``OUT_DIR/certs``
  (for trying it out; use your own PKI on a robot).

The roles, from the catalog (so a new endpoint gets the right role by its kind):

* ``viewer``: subscribe to everything the robot publishes (state, sensors, action
  feedback and status, ``_gateway/events``, ``clock``), query ``_gateway/*`` and the
  read-only services (``map_manager``'s ``get_*``); nothing else reaches the gateway;
* ``operator``: what the viewer may, and publish commands, call every service, send,
  cancel and follow goals (and any ``_sim/`` key), declare the dead-man token
  ``_client/*/stop_on_loss`` (a right to stop the whole robot: docs/wire.md);
* ``gateway``: the gateway's own user, for the helper processes it starts: the only
  one whose samples on the robot's state keys are let through.

Zenoh refuses a client without a valid user and password when the session opens. What
a role may not do never reaches the gateway: a viewer's goal query ends at once with no
reply (not after its timeout), its command samples are dropped, and nobody but the gateway's user
can publish on a state key, so a spoofing peer's samples never reach a subscriber.
"""

from __future__ import annotations

import argparse
import json
import secrets
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from schemas import ENDPOINTS  # noqa: E402
from schemas.catalog import READ_ONLY_SERVICES  # noqa: E402

ALL = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]


def keys(names: list[str], namespace: str) -> list[str]:
    ns = namespace.strip("/")
    return sorted({f"{ns}/{n.lstrip('/')}" if ns else n.lstrip("/") for n in names})


def access_control(namespace: str = "") -> dict[str, Any]:
    """The access-control section: rules by role, from the catalog."""
    command_topics = [n for e in ENDPOINTS if e.kind == "sub" for n in e.names()]
    services = [n for e in ENDPOINTS if e.kind in ("srv", "act") for n in e.names()]
    read_only = [n for e in ENDPOINTS if e.name in READ_ONLY_SERVICES for n in e.names()]
    gw = keys(["_gateway/**"], namespace)
    rules = [
        {
            "id": "egress",  # what the gateway sends: all of it, to every user
            "permission": "allow",
            "flows": ["egress"],
            "messages": ALL,
            "key_exprs": ["**"],
        },
        {
            "id": "observe",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            "key_exprs": ["**"],
        },
        {
            "id": "ask_read_only",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["query"],
            "key_exprs": gw + keys(read_only, namespace),
        },
        {
            "id": "command",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["put"],
            "key_exprs": keys(command_topics, namespace),
        },
        {
            "id": "call",  # services, and every action's send_goal, cancel_goal, get_result
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["query"],
            "key_exprs": keys(services, namespace)
            + keys([f"{n}/_action/*" for n in services], namespace)
            + keys(["_sim/**"], namespace),
        },
        {
            # the dead-man token: a right to stop the whole robot, others' goals
            # included (docs/wire.md), so only its own key and only for operators
            "id": "stop_on_loss",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["liveliness_token"],
            "key_exprs": keys(["_client/*/stop_on_loss"], namespace),
        },
        {
            "id": "everything",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ALL,
            "key_exprs": ["**"],
        },
    ]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [
            {"id": "viewer", "usernames": ["viewer"]},
            {"id": "operator", "usernames": ["operator"]},
            {"id": "gateway", "usernames": ["gateway"]},
        ],
        "policies": [
            {"rules": ["egress", "observe", "ask_read_only"], "subjects": ["viewer"]},
            {
                "rules": [
                    "egress",
                    "observe",
                    "ask_read_only",
                    "command",
                    "call",
                    "stop_on_loss",
                ],
                "subjects": ["operator"],
            },
            {"rules": ["egress", "everything"], "subjects": ["gateway"]},
        ],
    }


def write(out: Path, port: int, namespace: str, certs: Path) -> dict[str, str]:
    """Write the files; returns the users and their passwords."""
    out.mkdir(parents=True, exist_ok=True)
    users = {u: secrets.token_urlsafe(18) for u in ("gateway", "viewer", "operator")}
    dictionary = out / "users.txt"
    dictionary.write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    dictionary.chmod(0o600)
    ca, cert, key = (str((certs / n).resolve()) for n in ("ca.pem", "cert.pem", "key.pem"))
    endpoint = f"tls/127.0.0.1:{port}"
    gateway = {
        "mode": "peer",
        "listen": {"endpoints": [endpoint]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "auth": {
                "usrpwd": {
                    "user": "gateway",
                    "password": users["gateway"],
                    "dictionary_file": str(dictionary.resolve()),
                }
            },
            "link": {
                "tls": {
                    "listen_certificate": cert,
                    "listen_private_key": key,
                    "root_ca_certificate": ca,
                }
            },
        },
        "access_control": access_control(namespace),
    }
    header = "// Written by examples/secure/make_config.py; see its docstring.\n"
    (out / "gateway.json5").write_text(header + json.dumps(gateway, indent=2) + "\n")
    for role in ("viewer", "operator", "gateway"):
        client = {
            "mode": "client",
            "connect": {"endpoints": [endpoint]},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {
                "auth": {"usrpwd": {"user": role, "password": users[role]}},
                "link": {"tls": {"root_ca_certificate": ca}},
            },
        }
        name = "helper.json5" if role == "gateway" else f"{role}.json5"
        (out / name).write_text(header + json.dumps(client, indent=2) + "\n")
        (out / name).chmod(0o600)
    (out / "gateway.json5").chmod(0o600)
    return users


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--port", type=int, default=7447)
    ap.add_argument("--namespace", default="")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--certs", type=Path, help="a folder with ca.pem, cert.pem and key.pem")
    g.add_argument("--make-certs", action="store_true", help="make a throw-away CA")
    a = ap.parse_args()
    certs = a.certs
    if a.make_certs:
        sys.path.insert(0, str(ROOT / "tests"))
        from certs import make_certs  # the tests' helper: cryptography, for a day

        certs = a.out / "certs"
        make_certs(certs)
    write(a.out, a.port, a.namespace, certs)
    print(f"wrote {a.out}/gateway.json5, viewer.json5, operator.json5, helper.json5, users.txt")
    print(f"  rgw sim --zenoh-config {a.out}/gateway.json5")
    print(f"  rgw info --zenoh-config {a.out}/viewer.json5")


if __name__ == "__main__":
    main()
