"""Write a fleet's Zenoh configuration: two linked routers, robot and operator accounts,
and access control that lets each robot's operator command that robot only.

    python examples/fleet/make_config.py OUT_DIR [--port 7447] [--port-b 7448]
        [--robots r1,r2,r3]

Writes into ``OUT_DIR`` (passwords fresh and random, files mode 0600):

* ``router.json5`` for ``rgw router --zenoh-config``: router A (site A) on
  ``tcp/127.0.0.1:PORT``, ``usrpwd`` authentication against ``users.txt`` and Zenoh's
  access control (default: deny);
* ``router_b.json5``: router B (site B) on ``tcp/127.0.0.1:PORT_B``, linked to router A
  with the ``router`` account, with the same accounts and rules for its own sessions
  (each router checks the sessions connected to it: one policy, enforced at every site);
* ``robot.json5`` for ``rgw serve|sim --zenoh-config``: a gateway, a peer that connects
  to router A with the ``robot`` account;
* ``operator_<ns>.json5`` for each robot, and ``fleet.json5`` (the fleet manager, who
  may command every robot), for ``rgw --zenoh-config`` and
  ``connect(..., config_file=...)``;
* ``users.txt``, router A's ``user:password`` dictionary.

What each account may do, on either router:

* ``robot`` and ``router``: everything (a robot serves its keys; router B's link carries
  what router B let through);
* ``fleet``: everything;
* ``operator_<ns>``: watch the whole fleet (subscribe to every key, liveliness,
  ``**/_gateway/info``, so ``rgw fleet`` lists every robot) and send anything to
  ``<ns>/**`` only: a command, a service call or a goal for another robot never leaves
  the router (a query gets no reply at once, a sample is dropped).
"""

from __future__ import annotations

import argparse
import json
import secrets
from pathlib import Path
from typing import Any

#: every message kind Zenoh's access control knows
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
NO_GOSSIP = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}


def access_control(robots: list[str], routers: list[str] = ()) -> dict[str, Any]:  # type: ignore[assignment]
    """Rules per account (see the module's docstring); ``routers``: the Zenoh ids of the
    routers this one connects out to, which authenticate to nobody on that link."""
    rules: list[dict[str, Any]] = [
        {
            "id": "egress",  # what the router sends on: all of it, to every account
            "permission": "allow",
            "flows": ["egress"],
            "messages": ALL,
            "key_exprs": ["**"],
        },
        {
            "id": "everything",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ALL,
            "key_exprs": ["**"],
        },
        {
            "id": "watch",  # read the whole fleet; ask every gateway who it is
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            "key_exprs": ["**"],
        },
        {
            "id": "who",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["query"],
            "key_exprs": ["**/_gateway/info"],
        },
    ]
    subjects: list[dict[str, Any]] = [
        {"id": "robots", "usernames": ["robot", "router"]},
        {"id": "fleet", "usernames": ["fleet"]},
    ]
    policies: list[dict[str, Any]] = [
        {"rules": ["egress", "everything"], "subjects": ["robots", "fleet"]},
    ]
    if routers:
        subjects.append({"id": "linked_routers", "zids": list(routers)})
        policies.append({"rules": ["egress", "everything"], "subjects": ["linked_routers"]})
    for ns in robots:
        rules.append(
            {
                "id": f"command_{ns}",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ALL,
                "key_exprs": [f"{ns}/**"],
            }
        )
        subjects.append({"id": f"operator_{ns}", "usernames": [f"operator_{ns}"]})
        policies.append(
            {"rules": ["egress", "watch", "who", f"command_{ns}"], "subjects": [f"operator_{ns}"]}
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _write(path: Path, obj: dict[str, Any]) -> None:
    header = "// Written by examples/fleet/make_config.py; see its docstring.\n"
    path.write_text(header + json.dumps(obj, indent=2) + "\n")
    path.chmod(0o600)


def write(out: Path, port: int, port_b: int, robots: list[str]) -> dict[str, str]:
    """Write the files; returns the accounts and their passwords."""
    out.mkdir(parents=True, exist_ok=True)
    accounts = ["router", "robot", "fleet", *(f"operator_{ns}" for ns in robots)]
    users = {u: secrets.token_urlsafe(18) for u in accounts}
    dictionary = out / "users.txt"
    dictionary.write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    dictionary.chmod(0o600)
    a, b = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{port_b}"
    dictionary_file = str(dictionary.resolve())

    def auth(user: str) -> dict[str, Any]:
        return {"auth": {"usrpwd": {"user": user, "password": users[user]}}}

    # Router A's id, fixed so that router B's rules can name the link it opens to A: on
    # that link A authenticates to nobody (usrpwd authenticates the side that connects).
    router_a = "a" + secrets.token_hex(15)  # a Zenoh id: hex, no leading 0
    _write(
        out / "router.json5",
        {
            "id": router_a,
            "mode": "router",
            "listen": {"endpoints": [a]},
            "scouting": NO_GOSSIP,
            "transport": {"auth": {"usrpwd": {"dictionary_file": dictionary_file}}},
            "access_control": access_control(robots),
        },
    )
    router_b_auth = auth("router")
    router_b_auth["auth"]["usrpwd"]["dictionary_file"] = dictionary_file
    _write(
        out / "router_b.json5",
        {
            "mode": "router",
            "listen": {"endpoints": [b]},
            "connect": {"endpoints": [a]},
            "scouting": NO_GOSSIP,
            "transport": router_b_auth,
            "access_control": access_control(robots, [router_a]),
        },
    )
    _write(
        out / "robot.json5",
        {
            # a robot connects out and listens nowhere (it may sit behind NAT)
            "mode": "peer",
            "listen": {"endpoints": []},
            "connect": {"endpoints": [a]},
            "scouting": NO_GOSSIP,
            "transport": auth("robot"),
        },
    )
    for user in ("fleet", *(f"operator_{ns}" for ns in robots)):
        _write(
            out / f"{user}.json5",
            {
                "mode": "client",
                "connect": {"endpoints": [a]},
                "scouting": NO_GOSSIP,
                "transport": auth(user),
            },
        )
    return users


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--port", type=int, default=7447, help="router A's port (default 7447)")
    ap.add_argument("--port-b", type=int, default=7448, help="router B's port (default 7448)")
    ap.add_argument("--robots", default="r1,r2,r3", help="namespaces, comma-separated")
    a = ap.parse_args()
    robots = [r.strip() for r in a.robots.split(",") if r.strip()]
    write(a.out, a.port, a.port_b, robots)
    print(f"wrote {a.out}/router.json5, router_b.json5, robot.json5, fleet.json5, users.txt,")
    print(f"  and operator_{{{','.join(robots)}}}.json5")


if __name__ == "__main__":
    main()
