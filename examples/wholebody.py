"""Section 2 of the document: properties, joint and line moves, streaming, stop.

python examples/wholebody.py [tcp/127.0.0.1:7447]
"""

import math
import sys
import time

from gateway.client import connect

MOVE = "/control/move_robot"


def main() -> None:
    locator = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    with connect(locator) as robot:
        r = robot.call("/control/set_property", {"property_type": "SpeedRatio", "value": "0.5"})
        print(f"SpeedRatio 0.5: request {r.request_id}, {r.message}")

        res = robot.action(
            MOVE,
            {"type": "MoveJoint", "motion_group": "Torso", "target": [0.05, -0.1, 0.05]},
            timeout=60,
        )
        print(f"MoveJoint Torso: {res.result}")

        st = robot.next("/feedback/robot_server_state")
        left = list(st.ee_pose[:7])
        print(f"left tool at {[round(x, 3) for x in left[:3]]}")
        goal = left.copy()
        goal[0] += 0.05
        goal[2] += 0.05
        res = robot.action(
            MOVE,
            {"type": "MoveLine", "motion_group": "Primary", "target": goal},
            on_feedback=lambda f: None,
            timeout=60,
        )
        print(f"MoveLine Primary 5 cm forward and up: {res.result}")

        far = [2.0, 0.3, 1.2, 1.0, 0.0, 0.0, 0.0]
        res = robot.action(
            MOVE, {"type": "MoveLine", "motion_group": "Primary", "target": far}, timeout=60
        )
        print(f"MoveLine out of reach: success={res.result.success}: {res.result.message}")

        # stream the right arm's first joint along a sine, 100 Hz, for 2 s
        st = robot.next("/feedback/robot_server_state")
        base = list(st.joint_position[13:20])
        res = robot.action(
            MOVE, {"type": "StartJointStreaming", "motion_group": "Secondary"}, timeout=30
        )
        rid = res.result.request_id
        t0 = time.monotonic()
        for k in range(200):
            while time.monotonic() < t0 + k / 100:
                time.sleep(0.0005)
            x = base.copy()
            x[0] += 0.2 * math.sin(math.pi * k / 100)
            robot.publish(
                "/control/streaming_command",
                {"request_id": rid, "position": x, "streaming_finished": k == 199},
            )
        print(f"streamed 200 frames to stream {rid}")

        g = robot.send_goal(
            MOVE, {"type": "MoveJoint", "motion_group": "Torso", "target": [0.0, 0.0, 0.0]}
        )
        time.sleep(0.2)
        stop = robot.action(MOVE, {"type": "StopMove", "motion_group": "WholeBody"}, timeout=30)
        print(f"StopMove: {stop.result.message}; the move it stopped: {g.result().result}")
        st = robot.next("/feedback/robot_server_state")
        print(
            f"state: {st.status}, queued {st.latest_queued_id}, finished "
            f"{st.latest_finished_id}, dropped {st.latest_errordrop_id}"
        )


if __name__ == "__main__":
    main()
