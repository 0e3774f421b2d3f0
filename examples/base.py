"""Sections 3, 4 and 5 of the document: a hand, the base, odometry, IMU and lidars.

python examples/base.py [tcp/127.0.0.1:7447]
"""

import math
import sys
import time

from gateway.client import connect


def main() -> None:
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
        # than real time), a command every 0.1 s; to the left it meets the room's table
        while odom.header.stamp.to_seconds() - t0 < 3.0:
            robot.publish("/control/cmd_vel", {"linear": {"x": 0.3}, "angular": {"z": -0.2}})
            time.sleep(0.1)
            odom = robot.next("/feedback/odom")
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
        print(f"robot status: {robot.state.status}")  # Error after a collision


if __name__ == "__main__":
    main()
