"""Section 2 of the document: properties, joint and line moves, streaming, stop.

python examples/wholebody.py [tcp/127.0.0.1:7447]

With the typed parts: each motion is a handle (``result`` raises GoalFailed when the
motion fails, and says why); a stream is a ``with`` block.
"""

import math
import sys
import time

from gateway.client import GoalFailed, connect


def main() -> None:
    locator = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    with connect(locator) as robot:
        r = robot.call("/control/set_property", {"property_type": "SpeedRatio", "value": "0.5"})
        print(f"SpeedRatio 0.5: request {r.request_id}, {r.message}")

        res = robot.torso.move_joint([0.05, -0.1, 0.05]).result(timeout=60)
        print(f"MoveJoint Torso: {res}")

        pose = robot.left_arm.pose  # [x, y, z, qw, qx, qy, qz]
        print(f"left tool at {[round(x, 3) for x in pose[:3]]}")
        pose[0] += 0.05
        pose[2] += 0.05
        res = robot.left_arm.move_line(pose).result(timeout=60)
        print(f"MoveLine Primary 5 cm forward and up: {res}")

        try:
            robot.left_arm.move_line([2.0, 0.3, 1.2, 1.0, 0.0, 0.0, 0.0]).result(timeout=60)
        except GoalFailed as e:
            print(f"MoveLine out of reach: success={e.result.success}: {e.result.message}")

        # stream the right arm's first joint along a sine, 100 Hz, for 2 s
        base = robot.right_arm.q
        with robot.right_arm.stream() as stream:
            t0 = time.monotonic()
            for k in range(200):
                while time.monotonic() < t0 + k / 100:
                    time.sleep(0.0005)
                x = base.copy()
                x[0] += 0.2 * math.sin(math.pi * k / 100)
                stream.send(x)
            rid = stream.request_id
        print(f"streamed 200 frames to stream {rid}")

        motion = robot.torso.move_joint([0.0, 0.0, 0.0])
        time.sleep(0.2)
        stop = robot.stop()
        try:
            stopped = motion.result(timeout=30).message
        except GoalFailed as e:
            stopped = e.result.message
        print(f"StopMove: {stop.message}; the move it stopped: {stopped}")
        st = robot.state
        print(
            f"state: {st.status}, queued {st.queued_id}, finished {st.finished_id}, "
            f"dropped {st.errordrop_id}"
        )


if __name__ == "__main__":
    main()
