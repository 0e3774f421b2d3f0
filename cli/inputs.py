"""Messages as people type them: YAML flow syntax (``'{linear: {x: 0.2}}'``) or JSON,
with scalars coerced to the schema's types before anything is sent.

YAML is parsed by PyYAML (``safe_load``, so JSON is accepted too, as in ``ros2 topic
pub``). The walk below follows ``msgspec.inspect.type_info`` of the request type, so the
rules come from the schemas, never from a list kept here: a number typed for a string field
becomes its text (``value: 0.5`` is ``"0.5"`` for SetProperty), a list of numbers for a
string field becomes ``"a, b, c"``, a system mode may be given by name, an unknown field
lists the valid ones and a bad enum value lists the allowed ones, each with a "did you
mean" when one is close.
"""

from __future__ import annotations

import difflib
from typing import Any

import msgspec
import msgspec.inspect as mi

from schemas import SYSTEM_MODES, SystemMode

from .exitcodes import USAGE, CliError


def suggest(word: str, choices: list[str] | tuple[str, ...]) -> str:
    """``" (did you mean X?)"`` for the closest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.6)
    if not close:
        lowered = {c.lower(): c for c in choices}
        close = [lowered[word.lower()]] if word.lower() in lowered else []
    return f" (did you mean {' or '.join(close)}?)" if close else ""


def parse(text: str | None) -> Any:
    """A message typed on the command line: YAML flow syntax or JSON; empty is ``{}``."""
    if text is None or not text.strip():
        return {}
    import yaml  # on use: 0.1 s of start-up otherwise

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise CliError(
            f"not valid YAML or JSON{where}: {problem} (e.g. '{{linear: {{x: 0.2}}}}')", USAGE
        ) from None


def coerce(obj: Any, type_: type[msgspec.Struct]) -> Any:
    """``obj`` with its scalars converted to what ``type_`` declares; raises CliError for
    an unknown field or a value outside an enum."""
    return _walk(obj, mi.type_info(type_), "")


def message(text: str | None, type_: type[msgspec.Struct]) -> Any:
    """Parse and coerce: what the SDK then checks against the catalog type."""
    obj = parse(text)
    if obj is None:
        obj = {}
    if not isinstance(obj, dict):
        raise CliError(
            f"a {type_.__name__} is a mapping of fields, got {type(obj).__name__} "
            f"{obj!r}; fields: {', '.join(field_names(type_))}",
            USAGE,
        )
    return coerce(obj, type_)


def field_names(type_: type[msgspec.Struct]) -> list[str]:
    info = mi.type_info(type_)
    assert isinstance(info, mi.StructType)
    return [f.encode_name for f in info.fields]


def _walk(obj: Any, t: mi.Type, path: str) -> Any:
    if isinstance(t, mi.StructType):
        return _struct(obj, t, path)
    if isinstance(t, (mi.ListType, mi.VarTupleType, mi.SetType, mi.FrozenSetType)):
        if isinstance(obj, list):
            return [_walk(x, t.item_type, f"{path}[{i}]") for i, x in enumerate(obj)]
        return obj
    if isinstance(t, mi.TupleType) and isinstance(obj, list):
        return [
            _walk(x, t.item_types[i], f"{path}[{i}]") if i < len(t.item_types) else x
            for i, x in enumerate(obj)
        ]
    if isinstance(t, mi.LiteralType):
        return _literal(obj, t, path)
    if isinstance(t, mi.StrType):
        if isinstance(obj, bool):
            return "true" if obj else "false"
        if isinstance(obj, (int, float)):
            return repr(obj) if isinstance(obj, float) else str(obj)
        if isinstance(obj, list) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in obj
        ):
            return ", ".join(str(x) for x in obj)
        return obj
    if isinstance(t, mi.FloatType):
        if isinstance(obj, str):
            try:
                return float(obj)
            except ValueError:
                return obj
        if isinstance(obj, int) and not isinstance(obj, bool):
            return float(obj)
        return obj
    if isinstance(t, mi.IntType):
        if isinstance(obj, float) and obj.is_integer():
            return int(obj)
        if isinstance(obj, str) and obj.strip().lstrip("-").isdigit():
            return int(obj)
        return obj
    if isinstance(t, mi.BoolType) and isinstance(obj, str):
        low = obj.strip().lower()
        if low in ("true", "yes", "on", "1"):
            return True
        if low in ("false", "no", "off", "0"):
            return False
    return obj


def _struct(obj: Any, t: mi.StructType, path: str) -> Any:
    if t.cls is SystemMode and isinstance(obj, (str, int)) and not isinstance(obj, bool):
        obj = {"mode": obj}  # `target_mode: MAPPING` or `target_mode: 3`
    if not isinstance(obj, dict):
        return obj
    fields = {f.encode_name: f for f in t.fields}
    out: dict[str, Any] = {}
    for k, v in obj.items():
        key = str(k)
        where = f"{path}.{key}" if path else key
        if key not in fields:
            raise CliError(
                f"{where}: {t.cls.__name__} has no field {key!r}{suggest(key, list(fields))}; "
                f"fields: {', '.join(fields)}",
                USAGE,
            )
        if t.cls is SystemMode and key == "mode" and isinstance(v, str):
            v = _mode_number(v, where)
        out[key] = _walk(v, fields[key].type, where)
    return out


def _mode_number(v: str, where: str) -> int | str:
    by_name = {name.upper(): n for n, name in SYSTEM_MODES.items()}
    if v.strip().isdigit():
        return int(v)
    if v.upper() in by_name:
        return by_name[v.upper()]
    names = [f"{n} ({name})" for n, name in SYSTEM_MODES.items()]
    raise CliError(
        f"{where}: {v!r} is not a system mode{suggest(v.upper(), list(by_name))}; "
        f"modes: {', '.join(names)}",
        USAGE,
    )


def _literal(obj: Any, t: mi.LiteralType, path: str) -> Any:
    if obj in t.values:
        return obj
    allowed = [str(v) for v in t.values]
    raise CliError(
        f"{path}: {obj!r} is not allowed{suggest(str(obj), allowed)}; "
        f"allowed: {', '.join(allowed)}",
        USAGE,
    )
