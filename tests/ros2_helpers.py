"""What the ROS 2 tests share: a ROS node, the simulator and the bridge as subprocesses,
spinning with a timeout, calls, rich sample values for every type, and an independent
reading of ROS messages."""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec

from .conftest import ROOT, GatewayProcess, free_port


class BridgeProcess:
    """``rgw ros2-bridge`` in a subprocess, ended by its pid."""

    def __init__(self, locator: str, log: Path, *extra: str) -> None:
        self._log = log.open("w")
        self.log_path = log
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cli.main", "ros2-bridge", "--connect", locator, *extra],
            cwd=ROOT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def wait_ready(self, timeout: float = 60) -> None:
        deadline = time.monotonic() + timeout
        while "endpoints bridged" not in self.log_path.read_text():
            assert self.proc.poll() is None, self.log_path.read_text()
            assert time.monotonic() < deadline, self.log_path.read_text()
            time.sleep(0.05)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.log_path.read_text()


@contextlib.contextmanager
def ros_node(name: str) -> Iterator[Any]:
    """rclpy initialised, and one node of the test's (a module's fixture)."""
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    node = Node(name)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown()


@contextlib.contextmanager
def sim_and_bridge(folder: Path) -> Iterator[tuple[GatewayProcess, BridgeProcess]]:
    """`rgw sim --speed 2` and `rgw ros2-bridge` on it, each ended by its pid; the
    bridge must end cleanly (no traceback, no "terminate called")."""
    gw = GatewayProcess(free_port(), folder, "--speed", "2", command="sim")
    try:
        gw.wait_ready(timeout=60)
        br = BridgeProcess(gw.locator, folder / "bridge.log")
        try:
            br.wait_ready()
            yield gw, br
        finally:
            log = br.stop()
        assert "terminate called" not in log and "Traceback" not in log, log
    finally:
        gw.stop()


def spin_until(node: Any, pred: Any, timeout: float = 20.0) -> bool:
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        rclpy.spin_once(node, timeout_sec=0.02)
    return bool(pred())


def call(node: Any, cls: Any, name: str, request: Any, timeout: float = 20.0) -> Any:
    client = node.create_client(cls, name)
    try:
        assert client.wait_for_service(timeout_sec=timeout), f"{name} is not served"
        future = client.call_async(request)
        assert spin_until(node, future.done, timeout), f"{name} did not answer"
        return future.result()
    finally:
        node.destroy_client(client)


# --- rich values: every field set, inside its ROS range, exact in float32 -----------


def rich(t: Any, k: int = 1) -> Any:
    """Builtins for a value of type ``t`` with every field away from its default."""
    return _rich(msgspec.inspect.type_info(t), k, None)


def _rich(info: Any, k: int, default: Any) -> Any:
    mi = msgspec.inspect
    if isinstance(info, mi.StructType):
        out = {}
        for i, f in enumerate(info.fields):
            d = f.default if f.default is not mi.NODEFAULT else None
            if d is None and f.default_factory is not mi.NODEFAULT:
                d = f.default_factory()
            out[f.name] = _rich(f.type, k + i, d)
        return out
    if isinstance(info, mi.ListType):
        n = len(default) if isinstance(default, list) and default else 2  # fixed-size arrays
        return [_rich(info.item_type, k + j, None) for j in range(n)]
    if isinstance(info, mi.FloatType):
        return k + 0.25
    if isinstance(info, mi.BoolType):
        return True
    if isinstance(info, mi.IntType):
        hi = info.le if info.le is not None else (info.lt - 1 if info.lt is not None else 1000)
        lo = info.ge if info.ge is not None else 0
        return max(lo, min(hi, 3 + k))
    if isinstance(info, mi.StrType):
        return f"s{k}"
    if isinstance(info, mi.LiteralType):
        return info.values[k % len(info.values)]
    if isinstance(info, mi.BytesType):
        return bytes([k % 256, (k + 1) % 256, (k + 2) % 256])
    raise TypeError(f"no rich value for {info!r}")


def ros_builtins(msg: Any) -> Any:
    """A ROS message as builtins, read field by field (independent of the bridge's code)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: ros_builtins(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if hasattr(msg, "tolist"):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [ros_builtins(x) for x in msg]
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    return msg


def expected_ros(value: Any, struct: Any) -> Any:
    """Struct builtins as the ROS message reads: ROS field names, no Zenoh-only fields,
    bytes as lists of ints."""
    from gateway.ros2.idl import ROS_FIELD_NAMES, ZENOH_ONLY

    info = msgspec.inspect.type_info(struct)
    return _expected(value, info, ROS_FIELD_NAMES, ZENOH_ONLY)


def _expected(value: Any, info: Any, names: Any, zenoh_only: Any) -> Any:
    mi = msgspec.inspect
    if isinstance(info, mi.StructType):
        owner = info.cls.__name__
        return {
            names.get((owner, f.name), f.name): _expected(value[f.name], f.type, names, zenoh_only)
            for f in info.fields
            if (owner, f.name) not in zenoh_only
        }
    if isinstance(info, mi.ListType):
        return [_expected(v, info.item_type, names, zenoh_only) for v in value]
    if isinstance(info, mi.BytesType):
        return list(value)
    return value


def same(a: Any, b: Any, rel: float = 1e-6) -> bool:
    """Equal, floats within float32 precision."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return (
            isinstance(a, (int, float))
            and isinstance(b, (int, float))
            and math.isclose(a, b, rel_tol=rel, abs_tol=1e-9)
        )
    return bool(a == b)
