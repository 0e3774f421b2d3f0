"""``rgw router``: a Zenoh router, so a fleet needs nothing but this package.

It is zenoh-python's own router (a session opened in ``router`` mode: the routing,
the links to other routers, authentication and access control are Zenoh's, not this
project's). Gateways connect to it as peers and clients as clients; routers linked to
each other (``--connect`` another router) route between sites. What decides each
setting is the gateway's rule (:mod:`gateway.transport.config`): a flag, then the
``--zenoh-config`` file, then loopback on ``tcp/127.0.0.1:7447`` with multicast
scouting and gossip off.

``--access-control FILE`` reads a JSON5 (or YAML) file holding Zenoh's
``access_control`` object (or a whole Zenoh configuration with one) and puts it in the
router's configuration: rules, subjects (``usernames`` need the ``transport/auth/usrpwd``
dictionary of the ``--zenoh-config`` file), policies, as Zenoh documents them
(https://zenoh.io/docs/manual/access-control). ``examples/fleet/`` has one.
"""

from __future__ import annotations

import argparse
import json

from .common import Subparsers, command, file_endpoints, locator, plain
from .exitcodes import CANNOT_SERVE, OK, USAGE, CliError

EXAMPLES = """
rgw router                                            # on tcp/127.0.0.1:7447, loopback only
rgw router --listen tcp/0.0.0.0:7447                  # a site's router, reachable on the LAN
rgw router --listen 127.0.0.1:7448 --connect 127.0.0.1:7447   # a second router, linked
rgw router --zenoh-config router.json5                # TLS, users, access control, all of it
rgw router --zenoh-config users.json5 --access-control acl.json5
"""


def register(sub: Subparsers) -> None:
    r = command(sub, "router", "run a Zenoh router for a fleet of gateways and clients", EXAMPLES)
    r.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="LOCATOR",
        help="where to listen, tcp/HOST:PORT or HOST:PORT (default tcp/127.0.0.1:7447)",
    )
    r.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="LOCATOR",
        help="another router to link to (repeat for several)",
    )
    r.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="a Zenoh configuration file: what it says wins unless a flag says otherwise",
    )
    r.add_argument(
        "--access-control",
        default=None,
        metavar="FILE",
        help="Zenoh access control (rules, subjects, policies) from a JSON5 or YAML file",
    )
    r.set_defaults(func=cmd_router)


def access_control(path: str) -> dict[str, object]:
    """The ``access_control`` object of ``path`` (the file itself, or its key)."""
    from gateway.transport.config import ConfigFileError, read_config_file

    try:
        data = read_config_file(path)
    except ConfigFileError as e:
        raise CliError(f"--access-control {e}", USAGE) from None
    acl = data.get("access_control", data)
    if not isinstance(acl, dict) or not {"rules", "policies"} <= acl.keys():
        raise CliError(
            f"--access-control {path}: Zenoh's access_control object has 'rules', "
            "'subjects' and 'policies' (https://zenoh.io/docs/manual/access-control)",
            USAGE,
        )
    return {"enabled": True, **acl}


def cmd_router(args: argparse.Namespace) -> int:
    from .serve import check_listen
    from .shutdown import Shutdown

    stop = Shutdown("rgw router").install().stop
    try:
        given = [locator(x) for x in args.listen] if args.listen else None
        links = [locator(x) for x in args.connect] if args.connect else None
    except CliError as e:
        raise CliError(f"--listen/--connect: {e.message}", CANNOT_SERVE) from None
    acl = access_control(args.access_control) if args.access_control else None
    listen = given or file_endpoints(args.zenoh_config, "listen") or ["tcp/127.0.0.1:7447"]
    check_listen(listen)
    import zenoh

    from gateway.transport.config import ConfigFileError, connect_endpoints, make_config
    from gateway.transport.keys import DEFAULT_ENDPOINT

    try:
        conf = make_config(
            "router", given, links, args.zenoh_config, fallback_listen=(DEFAULT_ENDPOINT,)
        )
        if acl is not None:
            conf.insert_json5("access_control", json.dumps(acl))
        session = zenoh.open(conf)
    except ConfigFileError as e:
        raise CliError(f"--zenoh-config: {e}", CANNOT_SERVE) from None
    except zenoh.ZError as e:
        raise CliError(f"cannot route on {', '.join(listen)}: {plain(e)}", CANNOT_SERVE) from None
    links = connect_endpoints(conf)
    linked = f", linked to {', '.join(links)}" if links else ""
    policy = ", access control on" if json.loads(conf.get_json("access_control/enabled")) else ""
    print(
        f"rgw router: Zenoh router {session.info.zid()} listening on {', '.join(listen)}"
        f"{linked}{policy}",
        flush=True,
    )
    try:
        stop.wait()
    finally:
        session.close()  # type: ignore[no-untyped-call]  # zenoh stub
    return OK
