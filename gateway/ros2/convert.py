"""Generic conversion between msgspec Structs and ROS 2 messages, by introspection.

No per-message code: the fields of both sides are read once per (ROS class, Struct)
pair into a plan and reused. Numeric sequences cross as whole arrays (``array.tolist``,
``ndarray.tolist``, ``bytes``), never element by element in Python.

``to_ros(struct, RosClass)`` builds a ROS message; ``fill_ros(ros_msg, struct)`` fills
one in place (a service response); ``from_ros(ros_msg, Struct)`` gives the builtins
(dicts, lists, bytes) of the Struct's wire form, unchecked, so that the gateway checks a
ROS command exactly as it checks one from Zenoh.
"""

from __future__ import annotations

import importlib
import typing
from typing import Any

import msgspec

from .idl import ROS_FIELD_NAMES


class InterfaceMissing(ImportError):
    """A ROS interface package is not installed (not built in this workspace)."""


def ros_class(type_name: str) -> Any:
    """``sensor_msgs/msg/JointState`` -> the rclpy class (srv/action: their class)."""
    pkg, kind, name = type_name.split("/")
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as e:
        raise InterfaceMissing(
            f"{type_name}: the interface package {pkg!r} is not built "
            f"here ({e.name} cannot be imported)"
        ) from None
    try:
        return getattr(module, name)
    except AttributeError:
        raise InterfaceMissing(f"{type_name}: {pkg} has no {kind} {name}") from None


def _struct_of(t: Any) -> type[msgspec.Struct] | None:
    return t if isinstance(t, type) and issubclass(t, msgspec.Struct) else None


def _list_item(t: Any) -> Any:
    return typing.get_args(t)[0] if typing.get_origin(t) is list else None


# plans: per (ROS class, Struct) a tuple of (Struct field, ROS field, how, nested Struct,
# nested ROS class)
Step = tuple[str, str, str, Any, Any]
_PLANS: dict[tuple[Any, Any], tuple[Step, ...]] = {}


def _plan(ros_cls: Any, struct: type[msgspec.Struct]) -> tuple[Step, ...]:
    key = (ros_cls, struct)
    plan = _PLANS.get(key)
    if plan is not None:
        return plan
    ros_fields = ros_cls.get_fields_and_field_types()
    probe = ros_cls()
    steps: list[Step] = []
    for f in msgspec.structs.fields(struct):
        rn = ROS_FIELD_NAMES.get((struct.__name__, f.name), f.name)
        if rn not in ros_fields:
            continue  # a field the server adds on Zenoh (ruling 10): not in the ROS type
        sub = _struct_of(f.type)
        item = _list_item(f.type)
        if sub is not None:
            steps.append((f.name, rn, "struct", sub, type(getattr(probe, rn))))
        elif item is not None and _struct_of(item) is not None:
            ros_t = ros_fields[rn]  # sequence<pkg/Name>
            inner = ros_t[ros_t.index("<") + 1 : ros_t.rindex(">")]
            pkg, name = inner.split("/")
            steps.append((f.name, rn, "structs", item, ros_class(f"{pkg}/msg/{name}")))
        elif f.type is bytes:
            steps.append((f.name, rn, "bytes", None, None))
        elif item is not None:
            steps.append((f.name, rn, "list", None, None))
        else:
            steps.append((f.name, rn, "value", None, None))
    plan = _PLANS[key] = tuple(steps)
    return plan


def fill_ros(msg: Any, obj: msgspec.Struct) -> Any:
    for name, rn, how, _, sub_cls in _plan(type(msg), type(obj)):
        v = getattr(obj, name)
        if how == "struct":
            fill_ros(getattr(msg, rn), v)
        elif how == "structs":
            setattr(msg, rn, [fill_ros(sub_cls(), x) for x in v])
        else:
            setattr(msg, rn, v)
    return msg


def to_ros(obj: msgspec.Struct, ros_cls: Any) -> Any:
    return fill_ros(ros_cls(), obj)


def from_ros(msg: Any, struct: type[msgspec.Struct]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, rn, how, sub, _ in _plan(type(msg), struct):
        v = getattr(msg, rn)
        if how == "struct":
            out[name] = from_ros(v, sub)
        elif how == "structs":
            out[name] = [from_ros(x, sub) for x in v]
        elif how == "bytes":
            out[name] = v.tobytes() if hasattr(v, "tobytes") else bytes(v)
        elif how == "list":
            out[name] = v.tolist() if hasattr(v, "tolist") else list(v)
        else:
            out[name] = v.item() if hasattr(v, "item") else v
    return out
