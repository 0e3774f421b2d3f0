"""Base classes and validation helpers shared by every schema module.

Two kinds of Struct, following the wire contract (docs/wire.md):

* :class:`Strict` for standard ROS types and everything a client sends (commands,
  requests, goals). Unknown fields are rejected, so a typo never silently does nothing.
* :class:`Lenient` for what the robot sends in its own custom types (states, responses,
  results, feedback). Readers ignore fields they do not know, so the server can add
  fields without breaking old clients.

Schema evolution rules: a field is never renamed, retyped or removed; a new field is
appended with a default; a Lenient type may gain fields in a minor version, a Strict
type only with a contract version bump (``CONTRACT_VERSION`` in ``schemas.gateway``).

Command-level rules (ranges, lengths, enums, unit quaternions) live in each command's
``__post_init__``, which msgspec runs both when a message is decoded and when it is
constructed in Python, and raise :class:`CommandError` naming the field and the rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Annotated, Final, TypeVar

import msgspec

PI = math.pi
QUAT_TOLERANCE = 1e-3

# Integer fields carry the range of their ROS type, so a client cannot send 2**64 or a
# 4,000-digit number where the robot expects an int32; msgspec checks it while decoding.
INT32_MIN: Final = -(2**31)
INT32_MAX: Final = 2**31 - 1
Int32 = Annotated[int, msgspec.Meta(ge=INT32_MIN, le=INT32_MAX)]
UInt8 = Annotated[int, msgspec.Meta(ge=0, le=2**8 - 1)]
UInt32 = Annotated[int, msgspec.Meta(ge=0, le=2**32 - 1)]
# A uint64 up to 2**63 - 1: msgspec's bounds must fit an int64, and no id gets near it.
UInt64 = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
#: ``builtin_interfaces/Time.nanosec``: a uint32 below one second.
Nanosec = Annotated[int, msgspec.Meta(ge=0, lt=1_000_000_000)]


#: How many characters of a client's value a refusal quotes.
QUOTE_LIMIT: Final = 32


def quote(value: object, limit: int = QUOTE_LIMIT) -> str:
    """A client's value as a refusal may quote it: escaped (``repr``), at most ``limit``
    characters of it, and its length when it was cut.

    >>> quote("NECK9")
    "'NECK9'"
    >>> quote("A" * 10_000, 4)
    "'AAAA'... (10000 characters)"
    """
    if isinstance(value, (str, bytes)) and len(value) > limit:
        unit = "characters" if isinstance(value, str) else "bytes"
        return f"{value[:limit]!r}... ({len(value)} {unit})"
    text = repr(value)
    if len(text) > limit + 2:
        return f"{text[:limit]}... ({len(text)} characters)"
    return text


class GatewayError(Exception):
    """The root of every error of the project: ``code`` (a short machine-readable word),
    ``message`` (for people) and ``field`` (the dotted path of the offending field, or
    ""). The whole tree is in ``gateway.transport.errors`` and ``gateway.client``."""

    def __init__(self, code: str, message: str, field: str = "") -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.field = field


class InputError(GatewayError, ValueError):
    """The caller's input is bad (a field breaks a rule): fix the call; nothing was sent
    or nothing changed. The group of CommandError and PayloadError."""


class CommandError(InputError):
    """A command or request broke a rule of the interface: ``CommandError(code, rule,
    field)``, the order of every error of the project.

    ``code`` is a short machine-readable word (``out_of_range``); ``rule`` the rule it
    broke; ``field`` the dotted path of the offending field (``target``,
    ``pose.orientation``, ``position[3]``); ``message`` is ``"field: rule"``.
    """

    def __init__(self, code: str, rule: str, field: str = "") -> None:
        super().__init__(code, f"{field}: {rule}" if field else rule, field)
        self.rule = rule


class Strict(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A standard ROS type, or a message a client sends: unknown fields are errors."""


class Lenient(msgspec.Struct, kw_only=True):
    """A custom type the robot sends: unknown fields are ignored by readers."""


def check_finite(field: str, values: Iterable[float]) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise CommandError("not_finite", f"must be a finite number, got {v}", f"{field}[{i}]")


def check_finite_scalar(field: str, value: float) -> None:
    if not math.isfinite(value):
        raise CommandError("not_finite", f"must be a finite number, got {value}", field)


def check_range(field: str, values: Sequence[float], lo: float, hi: float, unit: str = "") -> None:
    check_finite(field, values)
    for i, v in enumerate(values):
        if not lo <= v <= hi:
            u = f" {unit}" if unit else ""
            raise CommandError(
                "out_of_range", f"{v}{u} is out of range [{lo:g}, {hi:g}]{u}", f"{field}[{i}]"
            )


def check_scalar_range(field: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    check_finite_scalar(field, value)
    if not lo <= value <= hi:
        u = f" {unit}" if unit else ""
        raise CommandError("out_of_range", f"{value}{u} is out of range [{lo:g}, {hi:g}]{u}", field)


def check_length(field: str, values: Sequence[object], allowed: Iterable[int], why: str) -> None:
    allowed = tuple(allowed)
    if len(values) not in allowed:
        want = " or ".join(str(n) for n in allowed)
        raise CommandError("bad_length", f"{why} needs {want} values, got {len(values)}", field)


def check_unit_quaternion(field: str, q: Sequence[float]) -> None:
    """A quaternion is accepted when finite and of norm 1 within ``QUAT_TOLERANCE``."""
    check_finite(field, q)
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUAT_TOLERANCE:
        raise CommandError(
            "not_unit_quaternion",
            f"quaternion must have unit norm (within {QUAT_TOLERANCE:g}), got norm {norm:.6g}",
            field,
        )


def check_enum(field: str, value: object, allowed: Sequence[object]) -> None:
    if value not in allowed:
        options = ", ".join(repr(a) for a in allowed)
        raise CommandError("bad_enum", f"{quote(value)} is not one of {options}", field)


def check_names(
    field: str,
    names: Sequence[str],
    canonical: Callable[[str], str | None],
    known: Sequence[str],
    what: str,
) -> list[str]:
    """A non-empty list of distinct known names (as ``canonical`` spells them)."""
    if not names:
        raise CommandError("bad_length", f"must list at least one {what}", field)
    out: list[str] = []
    for i, n in enumerate(names):
        c = canonical(n)
        if c is None:
            raise CommandError(
                "unknown_name",
                f"unknown {what} {quote(n)}; {what}s are {', '.join(known)}",
                f"{field}[{i}]",
            )
        if c in out:
            raise CommandError("duplicate", f"{what} {quote(c)} is listed twice", f"{field}[{i}]")
        out.append(c)
    return out


def check_one_per_name(field: str, values: Sequence[float], names: Sequence[str]) -> None:
    if len(values) != len(names):
        raise CommandError(
            "bad_length", f"needs one value per name ({len(names)}), got {len(values)}", field
        )


def normalised(q: Sequence[float]) -> tuple[float, ...]:
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


# --- registry of ROS type names -> Structs, filled by the domain modules on import ---

S = type[msgspec.Struct]
T = TypeVar("T", bound=msgspec.Struct)


class ServiceType(msgspec.Struct, frozen=True):
    """A ROS service type: its full name and the Structs of its request and response."""

    name: str
    Request: S
    Response: S


class ActionType(msgspec.Struct, frozen=True):
    """A ROS action type: its full name and the Structs of its goal, result and feedback."""

    name: str
    Goal: S
    Result: S
    Feedback: S


MESSAGES: dict[str, S] = {}
SERVICES: dict[str, ServiceType] = {}
ACTIONS: dict[str, ActionType] = {}
#: Structs by their Python name, for the catalog's ``command`` column.
STRUCTS: dict[str, S] = {}


def message(name: str) -> Callable[[type[T]], type[T]]:
    """Register a Struct as the ROS message type ``name`` (``pkg/msg/Name``)."""

    def deco(cls: type[T]) -> type[T]:
        if name in MESSAGES:
            raise ValueError(f"message type {name} registered twice")
        MESSAGES[name] = cls
        STRUCTS[cls.__name__] = cls
        return cls

    return deco


def struct(cls: type[T]) -> type[T]:
    """Register a Struct by its Python name only (command variants of standard types)."""
    STRUCTS[cls.__name__] = cls
    return cls


def service(name: str, request: S, response: S) -> ServiceType:
    t = ServiceType(name, request, response)
    SERVICES[name] = t
    STRUCTS[request.__name__] = request
    STRUCTS[response.__name__] = response
    return t


def action(name: str, goal: S, result: S, feedback: S) -> ActionType:
    t = ActionType(name, goal, result, feedback)
    ACTIONS[name] = t
    for c in (goal, result, feedback):
        STRUCTS[c.__name__] = c
    return t
