"""Shared helpers for the benchmarks: sample messages and robust statistics."""

from __future__ import annotations

import math
import platform
import statistics
import time
from collections.abc import Callable

import schemas as S


def joint_state() -> S.JointState:
    return S.JointState(
        header=S.Header(stamp=S.Time(sec=12, nanosec=345678), frame_id=""),
        name=list(S.JOINT_NAMES),
        position=[0.1 * i for i in range(20)],
        velocity=[0.01 * i for i in range(20)],
        effort=[math.sin(i) for i in range(20)],
    )


def server_state() -> S.RobotServerState:
    return S.RobotServerState(
        timestamp=1_700_000_000_000_000_000,
        status="Running",
        run_mode="Position",
        latest_queued_id=42,
        latest_finished_id=41,
        latest_errordrop_id=0,
        motor_status=["OP"] * 20,
        motor_temperature=[33.5] * 20,
        motor_error_code=[0] * 20,
        joint_position=[0.1] * 20,
        joint_velocity=[0.0] * 20,
        joint_torque=[1.5] * 20,
        force_sensor=[0.0] * 12,
        ee_pose=[0.4, 0.2, 0.3, 1, 0, 0, 0] * 2,
        torso_pose_X_Z_RY=[0.0, 1.13, 0.0],
    )


def image() -> S.Image:
    return S.Image(
        header=S.Header(frame_id="left_eye"),
        height=480,
        width=640,
        encoding="rgb8",
        step=640 * 3,
        data=bytes(640 * 480 * 3),
    )


def per_call_us(fn: Callable[[], object], number: int, repeat: int = 7) -> float:
    """Median over ``repeat`` batches of the mean time per call, in microseconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t) / number * 1e6)
    return statistics.median(times)


def machine() -> str:
    import msgspec
    import zenoh  # noqa: F401

    return (
        f"Python {platform.python_version()}, msgspec {msgspec.__version__}, "
        f"{platform.machine()}, {platform.system()}"
    )
