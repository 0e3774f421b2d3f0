"""Typed converters between msgspec Structs and ROS 2 messages, built once per type.

For each (ROS class, Struct) pair the fields of both sides are read once and a small
Python function is generated for that pair (``exec`` of straight-line code: no loop over
fields, no per-field dispatch at run time), then cached:

* ``to_ros(struct, RosClass)`` builds a ROS message. Sequences are stored in the
  message's slots as they are (the msgspec ``list`` or ``bytes``): rclpy's C conversion
  reads any sequence, and ``bytes`` through the buffer protocol in one ``memcpy``, so an
  image's pixels are not copied into an ``array.array`` first. Fixed-size arrays
  (covariances) go through the public setter, which makes the numpy array the C side
  expects.
* ``fill_ros(ros_msg, struct)`` fills one in place (a service response).
* ``from_ros(ros_msg, Struct)`` gives the builtins (dicts, lists, bytes) of the Struct's
  wire form, unchecked, so that the gateway checks a ROS command exactly as it checks one
  from Zenoh.

Fields that exist on Zenoh only (ruling 10, ``idl.ZENOH_ONLY``) are not in the ROS type
and are left out; a ROS field the Struct does not have keeps its default.
"""

from __future__ import annotations

import importlib
import re
import typing
from collections.abc import Callable
from typing import Any

import msgspec

from .idl import ROS_FIELD_NAMES


class InterfaceMissing(ImportError):
    """A ROS interface package is not installed (not built in this environment)."""


def ros_class(type_name: str) -> Any:
    """``sensor_msgs/msg/JointState`` -> the rclpy class (srv/action: their class)."""
    pkg, kind, name = type_name.split("/")
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as e:
        raise InterfaceMissing(
            f"{type_name}: the interface package {pkg!r} is not built "
            f"here ({e.name} cannot be imported; run `rgw ros2-interfaces install`)"
        ) from None
    try:
        return getattr(module, name)
    except AttributeError:
        raise InterfaceMissing(f"{type_name}: {pkg} has no {kind} {name}") from None


def _struct_of(t: Any) -> type[msgspec.Struct] | None:
    return t if isinstance(t, type) and issubclass(t, msgspec.Struct) else None


def _list_item(t: Any) -> Any:
    return typing.get_args(t)[0] if typing.get_origin(t) is list else None


_FIXED = re.compile(r"\[\d+\]$")  # double[9]: a numpy array on the Python side
_TO: dict[tuple[Any, Any], Callable[[Any, Any], Any]] = {}
_FROM: dict[tuple[Any, Any], Callable[[Any], dict[str, Any]]] = {}


def _pairs(ros_cls: Any, struct: type[msgspec.Struct]) -> list[tuple[str, str, str, Any]]:
    """(Struct field, ROS field, ROS type, Struct field type) for the fields both have."""
    ros_fields = ros_cls.get_fields_and_field_types()
    owner = _ORIGINAL.get(struct, struct).__name__
    out = []
    for f in msgspec.structs.fields(struct):
        rn = ROS_FIELD_NAMES.get((owner, f.name), f.name)
        if rn in ros_fields:
            out.append((f.name, rn, ros_fields[rn], f.type))
    return out


def _nested_class(ros_type: str) -> Any:
    inner = ros_type[ros_type.index("<") + 1 : ros_type.rindex(">")]
    pkg, name = inner.split("/")
    return ros_class(f"{pkg}/msg/{name}")


def _filler(ros_cls: Any, struct: type[msgspec.Struct]) -> Callable[[Any, Any], Any]:
    """``fill(msg, obj) -> msg`` for this pair, generated once."""
    key = (ros_cls, struct)
    fn = _TO.get(key)
    if fn is not None:
        return fn
    probe = ros_cls()
    slots = set(getattr(ros_cls, "__slots__", ()))
    env: dict[str, Any] = {}
    lines = ["def fill(m, o):"]
    for k, (name, rn, rtype, ftype) in enumerate(_pairs(ros_cls, struct)):
        sub = _struct_of(ftype)
        item = _list_item(ftype)
        slot = f"m._{rn}" if f"_{rn}" in slots else f"m.{rn}"
        if sub is not None:  # a nested message: filled in place
            env[f"f{k}"] = _filler(type(getattr(probe, rn)), sub)
            lines.append(f"    f{k}(m.{rn}, o.{name})")
        elif item is not None and _struct_of(item) is not None:
            cls = _nested_class(rtype)
            env[f"f{k}"], env[f"c{k}"] = _filler(cls, _struct_of(item)), cls  # type: ignore[arg-type]
            lines.append(f"    {slot} = [f{k}(c{k}(), x) for x in o.{name}]")
        elif _FIXED.search(rtype):
            lines.append(f"    m.{rn} = o.{name}")  # the setter makes the numpy array
        else:
            lines.append(f"    {slot} = o.{name}")
    lines.append("    return m")
    exec("\n".join(lines), env)  # straight-line code for this pair only
    fn = _TO[key] = typing.cast(Callable[[Any, Any], Any], env["fill"])
    return fn


def _reader(ros_cls: Any, struct: type[msgspec.Struct]) -> Callable[[Any], dict[str, Any]]:
    """``read(msg) -> builtins`` for this pair, generated once."""
    key = (ros_cls, struct)
    fn = _FROM.get(key)
    if fn is not None:
        return fn
    probe = ros_cls()
    env: dict[str, Any] = {}
    items = []
    for k, (name, rn, rtype, ftype) in enumerate(_pairs(ros_cls, struct)):
        sub = _struct_of(ftype)
        item = _list_item(ftype)
        if sub is not None:
            env[f"r{k}"] = _reader(type(getattr(probe, rn)), sub)
            items.append(f"{name!r}: r{k}(m.{rn})")
        elif item is not None and _struct_of(item) is not None:
            env[f"r{k}"] = _reader(_nested_class(rtype), _struct_of(item))  # type: ignore[arg-type]
            items.append(f"{name!r}: [r{k}(x) for x in m.{rn}]")
        elif ftype is bytes:
            items.append(f"{name!r}: _bytes(m.{rn})")
        elif item is not None or _FIXED.search(rtype):
            items.append(f"{name!r}: _list(m.{rn})")
        else:
            items.append(f"{name!r}: _value(m.{rn})")
    env.update(_bytes=_as_bytes, _list=_as_list, _value=_as_value)
    exec("def read(m):\n    return {" + ", ".join(items) + "}\n", env)
    fn = _FROM[key] = typing.cast(Callable[[Any], dict[str, Any]], env["read"])
    return fn


def _as_bytes(v: Any) -> bytes:
    return v.tobytes() if hasattr(v, "tobytes") else bytes(v)


def _as_list(v: Any) -> list[Any]:
    return v.tolist() if hasattr(v, "tolist") else list(v)


def _as_value(v: Any) -> Any:
    return v.item() if hasattr(v, "item") else v


def ros_filler(ros_cls: Any, struct: type[msgspec.Struct]) -> Callable[[Any, Any], Any]:
    """``fill(ros_msg, obj) -> ros_msg``: every field of ``obj`` set in place, for a
    publisher's hot path (one message allocated once, filled per sample)."""
    return _filler(ros_cls, struct)


def from_ros_converter(ros_cls: Any, struct: type[msgspec.Struct]) -> Callable[[Any], Any]:
    return _reader(ros_cls, struct)


def fill_ros(msg: Any, obj: msgspec.Struct) -> Any:
    return _filler(type(msg), type(obj))(msg, obj)


def to_ros(obj: msgspec.Struct, ros_cls: Any) -> Any:
    return _filler(ros_cls, type(obj))(ros_cls(), obj)


def from_ros(msg: Any, struct: type[msgspec.Struct]) -> dict[str, Any]:
    return _reader(type(msg), struct)(msg)


_VIEWS: dict[Any, Any] = {}
_ORIGINAL: dict[Any, Any] = {}  # view -> the Struct it mirrors


def wire_view(struct: type[msgspec.Struct]) -> type[msgspec.Struct]:
    """A Struct with the fields of ``struct`` for decoding what the gateway published:
    ``bytes`` fields become ``memoryview`` (msgspec then points into the payload instead
    of copying an image), and the checks of ``__post_init__`` are left out (the gateway
    checked the message before publishing it). Built once per Struct."""
    view = _VIEWS.get(struct)
    if view is not None:
        return typing.cast(type[msgspec.Struct], view)
    fields: list[tuple[str, Any, Any]] = []
    for f in msgspec.structs.fields(struct):
        t: Any = f.type
        sub, item = _struct_of(t), _list_item(t)
        if sub is not None:
            t = wire_view(sub)
        elif item is not None and _struct_of(item) is not None:
            t = list[wire_view(item)]  # type: ignore[misc]
        elif t is bytes:
            t = memoryview
        if f.default is not msgspec.NODEFAULT:
            default = msgspec.field(default=f.default)
        elif f.default_factory is not msgspec.NODEFAULT:
            factory = f.default_factory
            if sub is not None:
                factory = t  # the view's own default
            default = msgspec.field(default_factory=factory)
        else:
            default = msgspec.NODEFAULT
        fields.append((f.name, t, default) if default is not msgspec.NODEFAULT else (f.name, t))  # type: ignore[arg-type]
    view = msgspec.defstruct(f"{struct.__name__}View", fields, kw_only=True)
    _VIEWS[struct] = view
    _ORIGINAL[view] = struct
    return view
