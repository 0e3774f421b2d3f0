"""Section 6 of the document with the SDK: watch the system mode, switch it.

    python examples/supervisor.py [tcp/127.0.0.1:7447] [MODE]

MODE is 1 AUTONOMOUS, 2 TELEOPERATION, 3 MAPPING or 4 ACT (default 3).
"""

import sys

from gateway.client import connect


def main() -> None:
    locator = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    mode = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    with connect(locator) as robot:
        status = robot.subscribe("/supervisor/system_status")
        now = status.wait(timeout=5)
        print(f"current mode: {now.current_mode.mode_name}, start-up: {now.startup_mode.mode_name}")
        res = robot.action(
            "/supervisor/change_system_mode",
            {"target_mode": {"mode": mode}},
            on_feedback=lambda fb: print(f"  {fb.progress:5.1f} % {fb.status}"),
            timeout=60,
        )
        print(f"result: {res.result.message}")
        after = status.wait(timeout=5, where=lambda s: s.current_mode.mode == mode)
        print(f"current mode: {after.current_mode.mode_name}")


if __name__ == "__main__":
    main()
