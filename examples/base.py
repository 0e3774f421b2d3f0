"""Sections 3, 4 and 5 of the document: a hand, the base, odometry, IMU and lidars.

python examples/base.py [tcp/127.0.0.1:7447]
"""

import math
import sys
import time
from typing import Any

from gateway.client import connect


def main() -> int:
    locator = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
    with connect(locator) as robot:
        # two fingers to 80 %: the part follows /feedback/hand/left until they are there
        index, middle = robot.left_hand.set({"INDEX MCP": 80, "MIDDLE MCP": 80}).result(20)
        print(f"left hand: index {index:.0f} %, middle {middle:.0f} %")

        scan = robot.next("/laser_scan/front")
        ahead = scan.ranges[len(scan.ranges) // 2]
        print(
            f"front lidar: wall {ahead:.2f} m ahead ({len(scan.ranges)} rays, "
            f"frame {scan.header.frame_id})"
        )
        imu = robot.next("/imu/chassis/refined")
        print(f"IMU at rest: {imu.linear_acceleration.z:.2f} m/s^2 up")

        first = robot.next("/feedback/odom")
        start, t0 = first.pose.pose.position, first.header.stamp.to_seconds()
        odom = first
        # a slow arc to the right for 3 s of the robot's clock (a simulator may run faster
        # than real time), a command every 0.1 s; to the left it meets the room's table.
        # Wherever the robot starts, it drives only while the front lidar sees room ahead
        # (run from another pose, the arc met the furniture: a protective stop).
        with robot.subscribe("/laser_scan/front", keep=1) as front:
            while odom.header.stamp.to_seconds() - t0 < 3.0:
                room = clearance(front.latest() or scan)
                if room < CLEARANCE:
                    print(f"stopping short: {room:.2f} m of room ahead")
                    break
                robot.publish("/control/cmd_vel", {"linear": {"x": 0.3}, "angular": {"z": -0.2}})
                time.sleep(0.1)
                odom = robot.next("/feedback/odom")
        robot.base.stop()
        p = odom.pose.pose
        yaw = 2 * math.atan2(p.orientation.z, p.orientation.w)
        print(
            f"odometry: moved {math.dist((start.x, start.y), (p.position.x, p.position.y)):.2f}"
            f" m, turned {yaw:.2f} rad, frame {odom.header.frame_id} -> "
            f"{odom.child_frame_id}"
        )
        stopped = robot.next(
            "/feedback/odom", timeout=10, where=lambda m: abs(m.twist.twist.linear.x) < 0.01
        )
        print(f"the watchdog stopped the base: {stopped.twist.twist.linear.x:.3f} m/s")
        motors = robot.next("/feedback/omni_chassis_motors")
        print(f"modules LF RF LB RB: {[round(a, 2) for a in motors.position]} rad")
        status = robot.state.status
        print(f"robot status: {status}")
        if status == "Error":  # a collision: say so, and exit with a failure
            print("the robot is in a protective stop: ClearError (rgw call ...) clears it")
            return 1
    return 0


def clearance(scan: Any) -> float:
    """The nearest return in the front lidar's sector the arc sweeps (60 deg right to
    20 deg left of ahead), in metres."""
    near = [
        r
        for i, r in enumerate(scan.ranges)
        if -1.05 <= scan.angle_min + i * scan.angle_increment <= 0.35
        and scan.range_min <= r <= scan.range_max
    ]
    return min(near, default=math.inf)


#: Metres of room ahead the arc needs to go on: the base's half length, 0.1 s of travel
#: at 0.3 m/s and the braking distance, with a margin.
CLEARANCE = 0.6


if __name__ == "__main__":
    sys.exit(main())
