"""The robot's services: a checked request, forwarded, and the robot's response.

The gateway has decoded and checked the request before :meth:`RobotService.call` sees
it. The call waits for the robot's answer at most ``timeout`` seconds; a server that is
not on the graph is refused at once as unavailable.

A robot behind ``rgw ros2-bridge`` (the stand-in) says a refusal as ``success = false``
with ``[code] reason`` in ``message``; that is read back into the same refusal
(``reply_err`` with the code), so a client sees what it sees on ``rgw sim``. Any other
``success = false`` is the robot's answer and passes as it is. SetProperty's response
has no ``success`` on ROS (ruling 10): ``request_id`` 0 means no id was taken, a
refusal (ruling 25), answered with ``success = false`` as the simulator answers it.
"""

from __future__ import annotations

import re
import threading
from typing import Any

import msgspec

from gateway.provider import Unavailable
from gateway.ros2.convert import from_ros_converter, ros_class, ros_filler
from schemas import SERVICES, CommandError, Endpoint

from .graph import Graph

#: ``[code] reason``: how the bridge says the gateway's reply_err in a ROS response.
BRIDGED_REFUSAL = re.compile(r"^\[([a-z_]+)\] (.*)$", re.DOTALL)


class RobotService:
    """One service of the robot, called through a ROS client."""

    def __init__(self, graph: Graph, e: Endpoint, ros_name: str, timeout: float = 30.0) -> None:
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0 s, got {timeout}")
        self.name, self.ros_name, self.timeout = e.name, ros_name, timeout
        srv = SERVICES[e.type]
        cls = ros_class(e.type)
        self._request = (cls.Request, ros_filler(cls.Request, srv.Request))
        self._read = from_ros_converter(cls.Response, srv.Response)
        self._response = srv.Response
        ros_fields = cls.Response.get_fields_and_field_types()
        self._success_of_id = "success" not in ros_fields and "request_id" in ros_fields
        self.client: Any = graph.node.create_client(cls, ros_name)
        graph.probe(e.name, self.client.service_is_ready)
        self.calls = 0

    def call(self, request: msgspec.Struct) -> msgspec.Struct:
        if not self.client.service_is_ready():
            raise Unavailable(
                f"{self.name}: the robot's server {self.ros_name} is not on the graph"
            )
        cls, fill = self._request
        done = threading.Event()
        future = self.client.call_async(fill(cls(), request))
        future.add_done_callback(lambda _f: done.set())
        self.calls += 1
        if not done.wait(self.timeout):
            self.client.remove_pending_request(future)
            raise Unavailable(f"{self.name}: the robot did not answer in {self.timeout:g} s")
        if future.exception() is not None:
            raise Unavailable(f"{self.name}: the call failed: {future.exception()}")
        out = self._read(future.result())
        if self._success_of_id:  # ruling 25: a refused request takes no id
            out["success"] = out.get("request_id", 0) != 0
            if not out["success"]:
                out["message"] = "the robot refused it (request_id 0: no id taken)"
        message = out.get("message")
        if out.get("success") is False and isinstance(message, str):
            m = BRIDGED_REFUSAL.match(message)
            if m is not None:
                raise CommandError(m.group(1), m.group(2))
        result: msgspec.Struct = msgspec.convert(out, self._response)
        return result
