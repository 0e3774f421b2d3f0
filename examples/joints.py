"""Section 1 of the document: joint feedback and joint position control.

    python examples/joints.py [tcp/127.0.0.1:7447]

Reads the 20 joints, then turns the head (NECK1) with /control/joint_position and waits
until the feedback shows it there. A bad command (an unknown joint) is refused: the
reason comes back on _gateway/events.
"""

import sys
import time

from gateway.client import connect


def main() -> None:
    locator = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    with connect(locator) as robot:
        js = robot.next("/feedback/joint")
        for name, q, e in zip(js.name, js.position, js.effort, strict=True):
            print(f"{name:9s} {q:+.3f} rad {e:+7.2f} Nm")

        joints = robot.subscribe("/feedback/joint")
        robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.5]})
        reached = joints.wait(timeout=20, where=lambda m: abs(m.position[4] - 0.5) < 1e-4)
        print(f"NECK1 reached {reached.position[4]:.3f} rad")

        events = robot.events()
        robot.node.publisher(robot.resolve("/control/joint_position")[0], "command").put(
            {"name": ["ELBOW"], "position": [0.1]}
        )  # sent raw: the SDK would refuse it
        deadline = time.monotonic() + 5
        while events.latest() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        ev = events.latest()
        print(f"refused: [{ev.code}] {ev.message}" if ev else "no event")
        robot.publish("/control/joint_position", {"name": ["NECK1"], "position": [0.0]})


if __name__ == "__main__":
    main()
