"""Move the torso of each robot of a fleet in turn, then back.

    python examples/fleet/torso_each.py [tcp/127.0.0.1:7447] [--zenoh-config FILE]

Finds every robot through the router (``discover``: the gateways' liveliness tokens and
one ``**/_gateway/info`` query), then opens each by its namespace and moves its torso
a little (KNEE +0.05 rad, BUTTOCK -0.05 rad) and back, one robot after the other.
``--zenoh-config`` is an account's file (``examples/fleet/make_config.py`` writes
``fleet.json5``, which may command every robot; an ``operator_rN.json5`` gets no reply
from any robot but rN).
"""

import argparse

import numpy as np

from gateway.client import GatewayError, connect, discover


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("locator", nargs="?", default="tcp/127.0.0.1:7447")
    ap.add_argument("--zenoh-config", default=None, metavar="FILE")
    a = ap.parse_args()
    robots = discover(a.locator, timeout=2.0, config_file=a.zenoh_config)
    if not robots:
        print(f"no robot answered through {a.locator}")
        return 1
    print(f"{len(robots)} robots: {', '.join(r.namespace or '(none)' for r in robots)}")
    failed = 0
    for r in robots:
        try:
            with connect(a.locator, namespace=r.namespace, config_file=a.zenoh_config) as robot:
                start = robot.torso.q  # ANKLE, KNEE, BUTTOCK (rad)
                target = start + np.array([0.0, 0.05, -0.05])
                moved = robot.torso.move_joint(target).result(timeout=60)
                to = np.round(target, 3).tolist()
                print(f"{r.namespace}: torso to {to}: success={moved.success}")
                robot.torso.move_joint(start).result(timeout=60)
                print(f"{r.namespace}: torso back")
        except GatewayError as e:  # refused by access control, gone, or failed
            print(f"{r.namespace}: {type(e).__name__}: {e}")
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
