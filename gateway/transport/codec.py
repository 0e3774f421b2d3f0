"""Payload codec: MessagePack by default, JSON accepted on every input.

Decoders are built once per (type, format) and reused; the encoders are shared. Every
failure becomes a :class:`PayloadError` that names the field and the rule, whatever
went wrong: malformed bytes, wrong type, unknown or missing field, or a rule of the
command's ``__post_init__``.
"""

from __future__ import annotations

import re
from typing import Any, Final, Literal, TypeVar, cast

import msgspec

from schemas import CommandError
from schemas._base import quote

from .errors import PayloadError

Format = Literal["msgpack", "json"]
MSGPACK: Final = "application/msgpack"
JSON: Final = "application/json"
MIME: Final[dict[Format, str]] = {"msgpack": MSGPACK, "json": JSON}
_JSON_MIMES: Final = frozenset({"application/json", "text/json"})
_MSGPACK_MIMES: Final = frozenset({"application/msgpack", "application/x-msgpack"})

T = TypeVar("T")

#: How deep a payload may nest; deeper is malformed (msgspec's own limit, Python's
#: recursion limit, is what stops it).
MAX_DEPTH: Final = 1000

__all__ = ["CODEC", "Codec", "Format", "PayloadError", "format_of", "translate"]


def format_of(encoding: str | None, payload: bytes) -> Format:
    """The payload's format from its Zenoh encoding; an unset or generic encoding
    (``zenoh/bytes`` from a plain client) is sniffed: a JSON object starts with ``{``."""
    mime = (encoding or "").split(";", 1)[0].strip().lower()
    if mime in _JSON_MIMES:
        return "json"
    if mime in _MSGPACK_MIMES:
        return "msgpack"
    head = payload.lstrip()[:1]
    return "json" if head in (b"{", b"[") else "msgpack"


_PATH_RE: Final = re.compile(r" - at `\$(?P<path>[^`]*)`$")
_UNKNOWN_RE: Final = re.compile(r"Object contains unknown field `(?P<f>[^`]+)`")
_MISSING_RE: Final = re.compile(r"Object missing required field `(?P<f>[^`]+)`")
_ENUM_RE: Final = re.compile(r"Invalid enum value (?P<v>.*)$", re.DOTALL)
#: The longest field name a refusal repeats (an unknown field is the client's text).
_FIELD_QUOTE: Final = 64


def _short_field(name: str) -> str:
    """A client's field name, escaped and cut (a 50 MB key must not become the message)."""
    if len(name) <= _FIELD_QUOTE and name.isprintable():
        return name
    short = quote(name[:_FIELD_QUOTE], _FIELD_QUOTE)[1:-1]  # escaped, without its quotes
    return f"{short}…" if len(name) > _FIELD_QUOTE else short


def _join(path: str, name: str) -> str:
    path = path.lstrip(".")
    return f"{path}.{name}" if path else name


def _allowed(type_: object, path: str) -> tuple[object, ...]:
    """The values a Literal field at ``path`` (``.a.b``) of ``type_`` allows, if any."""
    info: Any = msgspec.inspect.type_info(type_)
    for part in path.lstrip(".").split("."):
        if not isinstance(info, msgspec.inspect.StructType):
            return ()
        f = next((f for f in info.fields if f.encode_name == part.split("[")[0]), None)
        if f is None:
            return ()
        info = f.type
    return tuple(info.values) if isinstance(info, msgspec.inspect.LiteralType) else ()


def translate(err: msgspec.ValidationError, type_: object = None) -> PayloadError:
    cause = err.__cause__
    text = str(err)
    m = _PATH_RE.search(text)
    path = m.group("path") if m else ""
    bare = text[: m.start()] if m else text
    if isinstance(cause, CommandError):
        field = _join(path, cause.field) if path else cause.field
        return PayloadError(cause.code, f"{field}: {cause.rule}" if field else cause.rule, field)
    if (u := _UNKNOWN_RE.match(bare)) is not None:
        field = _join(path, _short_field(u.group("f")))
        return PayloadError("unknown_field", f"{field}: unknown field", field)
    if (u := _MISSING_RE.match(bare)) is not None:
        field = _join(path, u.group("f"))
        return PayloadError("missing_field", f"{field}: required field is missing", field)
    field = path.lstrip(".")
    if (u := _ENUM_RE.match(bare)) is not None:
        value = u.group("v")  # msgspec's repr of the client's value: keep a short prefix
        if len(value) > 34:
            value = f"{value[:33]}... ({len(value)} characters)"
        bare = f"Invalid enum value {value}"
        allowed = _allowed(type_, path) if type_ is not None else ()
        if allowed:
            bare += "; must be one of " + ", ".join(repr(a) for a in allowed)
        code = "bad_enum"
    elif ">=" in bare or "<=" in bare:
        code = "out_of_range"
    else:
        code = "wrong_type"
    return PayloadError(code, f"{field}: {bare}" if field else bare, field)


class Codec:
    """Encode and decode Structs in MessagePack or JSON.

    >>> from schemas import Time
    >>> c = Codec()
    >>> c.decode(c.encode(Time(sec=3), "json"), Time, "json").sec
    3
    """

    def __init__(self) -> None:
        self._enc_msgpack = msgspec.msgpack.Encoder()
        self._enc_json = msgspec.json.Encoder()
        self._decoders: dict[tuple[object, Format], Any] = {}

    def encode(self, obj: object, fmt: Format = "msgpack") -> bytes:
        if fmt == "msgpack":
            return self._enc_msgpack.encode(obj)
        return self._enc_json.encode(obj)

    def decoder(self, type_: type[T], fmt: Format) -> Any:
        key = (type_, fmt)
        d = self._decoders.get(key)
        if d is None:
            d = msgspec.msgpack.Decoder(type_) if fmt == "msgpack" else msgspec.json.Decoder(type_)
            self._decoders[key] = d
        return d

    def decode(self, payload: bytes | memoryview, type_: type[T], fmt: Format) -> T:
        """Decode and check; an empty payload is the type's default (``{}``)."""
        if not payload:
            payload = b"\x80" if fmt == "msgpack" else b"{}"
        try:
            return cast(T, self.decoder(type_, fmt).decode(payload))
        except msgspec.ValidationError as e:
            raise translate(e, type_) from e
        except msgspec.DecodeError as e:
            raise PayloadError("malformed", f"payload is not valid {fmt}: {e}") from e
        except RecursionError:
            # msgspec stops at the interpreter's recursion limit (about 1000 levels);
            # every type of the interface nests a few levels only.
            raise PayloadError(
                "malformed",
                f"payload nests deeper than {MAX_DEPTH} levels (arrays or maps in arrays ...)",
            ) from None


#: One shared codec: its decoders are thread-safe and worth reusing.
CODEC: Final = Codec()
