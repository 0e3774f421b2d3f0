"""A type as a person reads it, like ``ros2 interface show``: one field a line, nested
Structs indented, enums as their allowed values, defaults after ``=``, the docstring's
first paragraph as a comment. Built from ``msgspec.inspect.type_info``, so it is the
schema itself, never a second description of it."""

from __future__ import annotations

from typing import Any

import msgspec
import msgspec.inspect as mi


def type_name(t: mi.Type) -> str:
    if isinstance(t, mi.StructType):
        return t.cls.__name__
    if isinstance(t, mi.LiteralType):  # an empty string allowed shows as ""
        return " | ".join(str(v) if v != "" else '""' for v in t.values)
    if isinstance(t, (mi.ListType, mi.VarTupleType)):
        return type_name(t.item_type) + "[]"
    if isinstance(t, mi.TupleType):
        return "(" + ", ".join(type_name(x) for x in t.item_types) + ")"
    if isinstance(t, mi.UnionType):
        return " | ".join(type_name(x) for x in t.types)
    if isinstance(t, mi.IntType):
        lo = t.ge if t.ge is not None else t.gt
        hi = t.le if t.le is not None else t.lt
        if lo is None or hi is None:
            return "int"
        return f"int {'[' if t.ge is not None else '('}{lo}, {hi}{']' if t.le is not None else ')'}"
    return {
        mi.FloatType: "float",
        mi.StrType: "string",
        mi.BoolType: "bool",
        mi.BytesType: "bytes",
        mi.NoneType: "none",
    }.get(type(t), type(t).__name__.removesuffix("Type").lower())


def _doc(cls: type) -> str:
    text = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split()).replace("``", "")
    first = text.split(". ")[0].rstrip(".:")
    return first if len(first) <= 90 else first[:87] + "..."


def _lines(t: mi.StructType, indent: str, seen: set[type]) -> list[str]:
    out = []
    for f in t.fields:
        default = ""
        if f.default is not msgspec.NODEFAULT:
            default = f" = {msgspec.json.encode(f.default).decode()}"
        elif f.default_factory is not msgspec.NODEFAULT:
            default = f" = {msgspec.json.encode(f.default_factory()).decode()}"
        ft = f.type
        inner = ft.item_type if isinstance(ft, (mi.ListType, mi.VarTupleType)) else ft
        out.append(f"{indent}{f.encode_name}: {type_name(ft)}{default}")
        if isinstance(inner, mi.StructType) and inner.cls not in seen:
            out += _lines(inner, indent + "  ", seen | {inner.cls})
    return out


def show(type_: type[msgspec.Struct], title: str = "") -> str:
    info: Any = mi.type_info(type_)
    head = f"{title}{type_.__name__}"
    doc = _doc(type_)
    lines = [head + (f"    # {doc}" if doc else "")]
    return "\n".join(lines + _lines(info, "  ", {type_}))
