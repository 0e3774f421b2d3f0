"""``rgw list`` and ``rgw schema``: the interface itself, no gateway needed."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import msgspec
import msgspec.inspect as mi

from schemas import ACTIONS, BY_NAME, ENDPOINTS, MESSAGES, SERVICES, STRUCTS, Endpoint, type_of
from schemas import message_type as topic_type

from .common import Subparsers, command
from .exitcodes import OK, USAGE, CliError
from .inputs import suggest

LIST_EXAMPLES = """
rgw list                        # every endpoint of the document, with twins
rgw list --kind act             # the actions only
rgw list --json | jq '.[] | select(.kind=="srv") | .name'
"""
SCHEMA_EXAMPLES = """
rgw schema /control/move_robot          # an action by name: goal, result and feedback
rgw schema /control/move_robot --json   # as JSON Schema (the default in a pipe)
rgw schema --proto /control/move_robot  # a goal to edit and paste into `rgw action`
rgw schema sensor_msgs/msg/JointState
rgw schema MoveRobot_Goal
rgw schema --all --out docs/schema   # one JSON Schema file per type
"""


def register(sub: Subparsers) -> None:
    ls = command(
        sub, "list", "list every endpoint of the interface (no gateway needed)", LIST_EXAMPLES
    )
    ls.add_argument("--json", action="store_true", help="as JSON")
    ls.add_argument("--kind", choices=("pub", "sub", "srv", "act"), help="only this kind")
    ls.add_argument(
        "--sim",
        action="store_true",
        help="also the simulator's own _sim/... keys (not the robot's interface)",
    )
    ls.set_defaults(func=cmd_list)

    sc = command(
        sub,
        "schema",
        "show the types of an endpoint or a type (JSON Schema), or an example message",
        SCHEMA_EXAMPLES,
    )
    sc.add_argument("type", nargs="?", help="endpoint name, ROS type (pkg/msg/Name) or Struct")
    sc.add_argument(
        "--proto",
        action="store_true",
        help="print a ready-to-edit example message (YAML flow), like `ros2 interface proto`",
    )
    sc.add_argument(
        "--json",
        dest="as_json",
        action="store_const",
        const=True,
        default=None,
        help="JSON Schema (the default when stdout is not a terminal)",
    )
    sc.add_argument(
        "--text",
        dest="as_json",
        action="store_const",
        const=False,
        help="one field a line, like `ros2 interface show` (the default on a terminal)",
    )
    sc.add_argument("--all", action="store_true", help="every type of the interface")
    sc.add_argument("--out", default=None, metavar="DIR", help="with --all, write files here")
    sc.set_defaults(func=cmd_schema)


def catalog_rows() -> list[dict[str, Any]]:
    rows = []
    for e in ENDPOINTS:
        for n in e.names():
            rows.append(
                {
                    "name": n,
                    "kind": e.kind,
                    "type": e.type,
                    "twin_of": e.name if n != e.name else "",
                    "section": e.section,
                    "since": e.since,
                    "summary": e.summary,
                    "aliases": list(e.aliases) if n == e.name else [],
                    "extra": e.extra,
                }
            )
    return rows


def sim_rows() -> list[dict[str, Any]]:
    """The simulator's ``_sim/...`` keys as rows like the catalog's (``sim: true``)."""
    from schemas.protocol import SIM_KEYS

    return [
        {
            "name": k.name,
            "kind": k.kind,
            "type": k.type,
            "twin_of": "",
            "section": "sim",
            "since": k.since,
            "summary": k.summary,
            "aliases": [],
            "extra": False,
            "sim": True,
        }
        for k in SIM_KEYS
    ]


def cmd_list(args: argparse.Namespace) -> int:
    every = catalog_rows() + (sim_rows() if getattr(args, "sim", False) else [])
    rows = [r for r in every if not args.kind or r["kind"] == args.kind]
    if args.json:
        print(json.dumps(rows, indent=2))
        return OK
    w = max(len(r["name"]) for r in rows)
    wt = max(len(r["type"]) for r in rows)
    print(f"{'NAME':<{w}}  KIND  {'TYPE':<{wt}}  SINCE")
    for r in rows:
        print(f"{r['name']:<{w}}  {r['kind']:<4}  {r['type']:<{wt}}  {r['since']}")
    twins = sum(1 for r in rows if r["twin_of"])
    extra = sum(1 for r in rows if r["extra"])
    sim = sum(1 for r in rows if r.get("sim"))
    doc = len(rows) - extra - sim
    print(
        f"\n{doc} names ({doc - twins} endpoints and {twins} simulation twins)"
        + (f", and {extra} sim extras that the document does not list" if extra else "")
        + (f", and {sim} _sim/ keys of the simulator (rgw call _sim/...)" if sim else "")
    )
    return OK


def all_types() -> dict[str, type[msgspec.Struct]]:
    """Every type of the interface by its ROS name (services and actions split into
    their parts: ``pkg/srv/Name_Request``) plus the command variants."""
    out: dict[str, type[msgspec.Struct]] = dict(MESSAGES)
    for n, s in SERVICES.items():
        out[f"{n}_Request"], out[f"{n}_Response"] = s.Request, s.Response
    for n, a in ACTIONS.items():
        out[f"{n}_Goal"], out[f"{n}_Result"], out[f"{n}_Feedback"] = a.Goal, a.Result, a.Feedback
    for e in ENDPOINTS:
        if e.command:
            out[f"robot_gateway/command/{e.command}"] = STRUCTS[e.command]
        if e.json:  # what a std_msgs/String topic carries in ``data``
            out[f"robot_gateway/json/{e.json}"] = STRUCTS[e.json]
    return out


def parts(e: Endpoint) -> dict[str, type[msgspec.Struct]]:
    """The types an endpoint carries, by role."""
    if e.kind == "act":
        a = ACTIONS[e.type]
        return {"goal": a.Goal, "result": a.Result, "feedback": a.Feedback}
    if e.kind == "srv":
        s = SERVICES[e.type]
        return {"request": s.Request, "response": s.Response}
    return {"message": topic_type(e)}


def resolve_type(name: str) -> tuple[Endpoint | None, type[msgspec.Struct] | None]:
    """An endpoint (by name, leading slash optional) or a type (ROS or Struct name)."""
    n = name if name.startswith("/") else "/" + name
    if n in BY_NAME:
        return BY_NAME[n], None
    types = all_types()
    if name in types:
        return None, types[name]
    try:
        return None, type_of(name)
    except KeyError:
        pool = [*BY_NAME, *types, *STRUCTS]
        raise CliError(
            f"{name}: no endpoint or type of that name{suggest(name, pool)} "
            "(see `rgw list`, `rgw schema --all`)",
            USAGE,
        ) from None


def example(t: mi.Type) -> Any:
    """A value of ``t`` to start editing from: defaults where the schema has them."""
    if isinstance(t, mi.StructType):
        out = {}
        for f in t.fields:
            if f.default is not msgspec.NODEFAULT:
                out[f.encode_name] = msgspec.to_builtins(f.default)
            elif f.default_factory is not msgspec.NODEFAULT:
                out[f.encode_name] = msgspec.to_builtins(f.default_factory())
            else:
                out[f.encode_name] = example(f.type)
        return out
    if isinstance(t, mi.LiteralType):
        return t.values[0]
    if isinstance(t, mi.StrType):
        return ""
    if isinstance(t, mi.BoolType):
        return False
    if isinstance(t, mi.IntType):
        return 0
    if isinstance(t, mi.FloatType):
        return 0.0
    if isinstance(t, mi.TupleType):
        return [example(x) for x in t.item_types]
    if isinstance(t, (mi.UnionType,)):
        return example(t.types[0])
    return [] if isinstance(t, (mi.ListType, mi.VarTupleType, mi.SetType)) else None


def proto(type_: type[msgspec.Struct]) -> str:
    """One line of YAML flow syntax, ready for `rgw pub/call/action`."""
    import yaml  # on use: 0.1 s of start-up otherwise

    text: str = yaml.safe_dump(
        example(mi.type_info(type_)), default_flow_style=True, sort_keys=False, width=math.inf
    )
    return text.strip()


def _schema(t: type[msgspec.Struct]) -> Any:
    return msgspec.json.schema(t)


def cmd_schema(args: argparse.Namespace) -> int:
    if args.all:
        types = all_types()
        if args.out:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            for n, ty in sorted(types.items()):
                (out / (n.replace("/", ".") + ".json")).write_text(
                    json.dumps(_schema(ty), indent=2, sort_keys=True) + "\n"
                )
            print(f"wrote {len(types)} schemas to {out}")
        else:
            all_ = {n: _schema(ty) for n, ty in sorted(types.items())}
            print(json.dumps(all_, indent=2, sort_keys=True))
        return OK
    if not args.type:
        raise CliError("give an endpoint name, a TYPE, or --all", USAGE)
    e, t = resolve_type(args.type)
    if args.proto:
        if e is not None:
            role = {"act": "goal", "srv": "request"}.get(e.kind, "message")
            t = parts(e)[role]
        assert t is not None
        print(proto(t))
        return OK
    as_json = (not sys.stdout.isatty()) if args.as_json is None else args.as_json
    if not as_json:
        from .show import show

        if e is None:
            assert t is not None
            print(show(t))
        else:
            print(f"{e.name}  ({e.kind}, {e.type}{', twin ' + e.twin if e.twin else ''})")
            print(f"# {e.summary}")
            for role, pt in parts(e).items():
                print(show(pt, f"{role}: "))
        return OK
    if e is None:
        assert t is not None
        print(json.dumps(_schema(t), indent=2, sort_keys=True))
        return OK
    doc = {
        "name": e.name,
        "kind": e.kind,
        "type": e.type,
        "twin": e.twin,
        "summary": e.summary,
        **{role: _schema(pt) for role, pt in parts(e).items()},
    }
    print(json.dumps(doc, indent=2, sort_keys=False))
    return OK
