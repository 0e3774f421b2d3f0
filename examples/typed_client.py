"""The SDK's generic calls, typed: a type checker knows what each name returns.

    python examples/typed_client.py [tcp/127.0.0.1:7447]

``robot.call(name, ...)`` and ``robot.next(name, ...)`` are overloaded on the catalog's
names (``gateway.client.typed`` writes the overloads), so mypy or pyright know that
``robot.call("/control/set_property", ...)`` is a ``SetProperty_Response`` and
``robot.next("/feedback/joint")`` a ``JointState``: the ``assert_type`` lines below are
checked by ``mypy --strict`` in the suite, and do nothing at run time.
"""

import asyncio
import sys
from typing import assert_type

from gateway.client import connect, connect_async
from schemas import GetMapList_Response, JointState, Odometry, SetProperty_Response

LOCATOR = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"


def sync() -> None:
    with connect(LOCATOR) as robot:
        reply = robot.call("/control/set_property", {"property_type": "SpeedRatio", "value": "1"})
        assert_type(reply, SetProperty_Response)
        print(f"SpeedRatio 1: success {reply.success}, request {reply.request_id}")
        joints = robot.next("/feedback/joint_sim")  # a twin: the same type
        assert_type(joints, JointState)
        print(f"{len(joints.name)} joints, first {joints.name[0]} at {joints.position[0]:+.3f}")


async def main_async() -> None:
    async with connect_async(LOCATOR) as robot:
        maps = await robot.call("/map_manager/get_map_list")
        assert_type(maps, GetMapList_Response)
        print(f"maps: {', '.join(maps.map_list)}")
        odom = await robot.next("/feedback/odom")
        assert_type(odom, Odometry)
        print(f"odometry in {odom.header.frame_id}")


if __name__ == "__main__":
    sync()
    asyncio.run(main_async())
