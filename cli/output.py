"""What ``rgw`` prints: pretty JSON for a person, one JSON object a line for a pipe.

``--jsonl`` is the default when stdout is not a terminal (``rgw echo ... | jq`` works),
``--field a.b`` prints one field (checked against the type before anything waits), and a
closed pipe ends the command quietly (``main`` catches BrokenPipeError).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import msgspec
import msgspec.inspect as mi

from .exitcodes import USAGE, CliError
from .inputs import suggest


def builtins(obj: Any) -> Any:
    return msgspec.to_builtins(obj, enc_hook=repr)


def is_terminal() -> bool:
    return sys.stdout.isatty()


def _parts(path: str) -> list[str]:
    return [p for p in path.replace("[", ".").replace("]", "").split(".") if p]


def check_field(type_: type[Any], path: str) -> None:
    """CliError (with the valid names) unless ``path`` names a field of ``type_``."""
    t: mi.Type = mi.type_info(type_)
    seen = ""
    for part in _parts(path):
        if isinstance(t, mi.UnionType):  # Optional[X]: look inside X
            inner = [x for x in t.types if not isinstance(x, mi.NoneType)]
            t = inner[0] if len(inner) == 1 else t
        if isinstance(t, mi.StructType):
            names = [f.encode_name for f in t.fields]
            if part not in names:
                raise CliError(
                    f"--field {path}: {t.cls.__name__} has no field {part!r}"
                    f"{suggest(part, names)}; fields: {', '.join(names)}",
                    USAGE,
                )
            t = next(f.type for f in t.fields if f.encode_name == part)
        elif isinstance(t, (mi.ListType, mi.VarTupleType, mi.TupleType)):
            if not part.lstrip("-").isdigit():
                raise CliError(f"--field {path}: {seen or 'it'} is a list; index it by number")
            t = t.item_types[int(part)] if isinstance(t, mi.TupleType) else t.item_type
        else:
            raise CliError(f"--field {path}: {seen} has no fields", USAGE)
        seen = f"{seen}.{part}" if seen else part


def select(obj: Any, path: str | None) -> Any:
    """The value at ``path`` (``a.b``, ``position.3`` or ``position[3]``) of builtins."""
    if not path:
        return obj
    for part in _parts(path):
        if isinstance(obj, list):
            try:
                obj = obj[int(part)]
            except (ValueError, IndexError):
                raise CliError(f"--field {path}: no element {part} (length {len(obj)})") from None
        elif isinstance(obj, dict):
            if part not in obj:
                raise CliError(f"--field {path}: no field {part!r}{suggest(part, list(obj))}")
            obj = obj[part]
        else:
            raise CliError(f"--field {path}: {part!r} of a {type(obj).__name__}")
    return obj


class Printer:
    """Prints messages one way for the whole command (call from one thread)."""

    def __init__(self, jsonl: bool | None = None, field: str | None = None) -> None:
        self.jsonl = (not is_terminal()) if jsonl is None else jsonl
        self.field = field

    def dumps(self, obj: Any) -> str:
        value = select(builtins(obj), self.field)
        if self.field and isinstance(value, str):
            return value  # as `ros2 topic echo --field` and `jq -r`: the text itself
        if self.jsonl:
            return json.dumps(value, ensure_ascii=False, separators=(",", ":"))
        if self.field and not isinstance(value, (dict, list)):
            return json.dumps(value)
        return json.dumps(value, indent=2, ensure_ascii=False)

    def emit(self, obj: Any) -> None:
        sys.stdout.write(self.dumps(obj) + "\n")
        if not self.jsonl and not self.field:
            sys.stdout.write("---\n")
        sys.stdout.flush()


def output_options(p: Any, field: bool = True) -> None:
    """``--jsonl`` / ``--pretty`` (and ``--field``) on a command that prints messages."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--jsonl",
        dest="jsonl",
        action="store_const",
        const=True,
        default=None,
        help="one JSON object a line (the default when stdout is not a terminal)",
    )
    g.add_argument(
        "--pretty",
        dest="jsonl",
        action="store_const",
        const=False,
        help="indented JSON (the default on a terminal)",
    )
    if field:
        p.add_argument(
            "--field",
            default=None,
            metavar="A.B",
            help="print only this field (e.g. position, header.stamp, position.3)",
        )
