"""Section 1 of the document: joint feedback and joint position control.

    python examples/joints.py [tcp/127.0.0.1:7447]

Reads the 20 joints, then turns the head (NECK1) with /control/joint_position (the
``robot.neck`` part) and waits until the feedback shows it there. A bad command (an
unknown joint) is refused: the reason comes back on _gateway/events.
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

        # the neck has no motion group: robot.neck sends /control/joint_position and
        # follows /feedback/joint until the joints are there
        reached = robot.neck.move_joint([0.5, 0.0], tol=1e-4).result(timeout=20)
        print(f"NECK1 reached {reached[0]:.3f} rad")

        events = robot.events()
        robot.node.publisher(robot.resolve("/control/joint_position")[0], "command").put(
            {"name": ["ELBOW"], "position": [0.1]}
        )  # sent raw: the SDK would refuse it
        deadline = time.monotonic() + 5
        while events.latest() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        ev = events.latest()
        print(f"refused: [{ev.code}] {ev.message}" if ev else "no event")
        robot.neck.move_joint([0.0, 0.0]).wait(timeout=20)


if __name__ == "__main__":
    main()
