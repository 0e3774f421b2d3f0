"""The SDK from asyncio: stream a topic while a service call and an action run.

python examples/asyncio_client.py [tcp/127.0.0.1:7447]
"""

import asyncio
import sys

from gateway.client import ServiceError, connect_async


async def main(locator: str) -> None:
    async with connect_async(locator) as robot:
        print(f"connected: backend {robot.info.backend}, names {robot.info.names}")

        async def watch() -> None:
            async for st in robot.stream("/supervisor/system_status"):
                print(f"status: {st.current_mode.mode_name}")

        watcher = asyncio.create_task(watch())
        try:
            reply = await robot.call("/map_manager/get_map_list")
            print(f"maps: {reply.map_list}")
        except ServiceError as e:
            print(f"get_map_list refused: [{e.code}] {e.message}")
        res = await robot.action(
            "/supervisor/change_system_mode", {"target_mode": {"mode": 1}}, timeout=60
        )
        print(f"switch: {res.result.message}")
        await asyncio.sleep(0.2)  # let the watcher print the new mode before we leave
        watcher.cancel()


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"))
