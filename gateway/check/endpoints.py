"""One check per endpoint of the catalog: it answers, or the gateway lists it as
unavailable and says so (WIRE.md "No silence"). Generated from ``schemas.catalog``, so
the suite covers every endpoint of the document and nothing is listed by hand.

How each kind answers without changing anything:

* a topic the robot publishes: a message arrives in the shared sample;
* a command topic: an input with an unknown field gets a ``_gateway/events`` record
  naming the field (it never reaches the robot);
* a service: the read-only ones (``map_manager``'s ``get_*``) are called; the others get
  a request with an unknown field and must refuse it naming the field;
* an action: a goal with an unknown field must be refused (``accepted: false``) with the
  code and field.

An endpoint the gateway lists as unavailable passes with that reason, once it has
answered (the refusal shows its key is there).
"""

from __future__ import annotations

from collections.abc import Callable

from schemas import ENDPOINTS, Endpoint
from schemas.catalog import READ_ONLY_SERVICES

from ..transport.errors import ServiceError
from .context import Context
from .registry import Check, CheckFailed, RegistryError, register

PROBE = b'{"x_rgw_check": 1}'
PROBE_FIELD = "x_rgw_check"


def _refused(what: str, code: str, field: str) -> str:
    if not code or code == "internal":
        raise CheckFailed(f"{what}: refused with code {code!r} (a rule's code was expected)")
    if code in ("unknown_field",) and field != PROBE_FIELD:
        raise CheckFailed(f"{what}: unknown_field names field {field!r}, not {PROBE_FIELD!r}")
    return f"refuses an unknown field ({code}, field {field or '-'})"


def _listed(ctx: Context, e: Endpoint, detail: str) -> str:
    listed = ctx.listed(e.name)
    if listed is None:
        raise CheckFailed(f"{ctx.served(e.name)} answers but is missing from _gateway/info")
    if listed.kind != e.kind or listed.type != e.type:
        raise CheckFailed(
            f"{listed.name}: _gateway/info says {listed.kind} {listed.type}, the document "
            f"{e.kind} {e.type}"
        )
    if not listed.available:
        return f"{detail}; {ctx.unavailable_reason(e.name)}"
    return detail


def _answers(e: Endpoint) -> Callable[[Context], str]:
    def fn(ctx: Context) -> str:
        served = ctx.served(e.name)
        if e.kind == "pub":
            if not ctx.available(e.name):
                return _listed(ctx, e, "publishes nothing")
            s = ctx.sample(e.name)
            if not s.count:
                raise CheckFailed(
                    f"{served}: listed available, but no message in the sample "
                    f"({ctx.options.duration:g} s of robot time, within "
                    f"{max(ctx.options.timeout, 2 * ctx.options.duration):g} s)"
                )
            return _listed(ctx, e, f"{s.count} messages")
        if e.kind == "sub":
            ev = ctx.put_raw(e.name, PROBE)
            return _listed(ctx, e, _refused(served, ev.code, ev.field) + " on _gateway/events")
        if e.kind == "srv":
            if e.name in READ_ONLY_SERVICES:
                try:
                    ctx.robot.call(e.name, timeout=ctx.options.timeout)
                except ServiceError as err:
                    if err.code != "unavailable":
                        raise CheckFailed(f"{served}: {err.code}: {err.message}") from None
                    return _listed(ctx, e, f"answers unavailable: {err.message}")
                return _listed(ctx, e, "answers")
            a = ctx.call_raw(e.name, PROBE)
            if a.err is None:
                raise CheckFailed(f"{served}: accepted a request with an unknown field: {a.ok}")
            return _listed(ctx, e, _refused(served, a.code(), a.field()))
        a = ctx.goal_raw(e.name, PROBE)
        if not isinstance(a.ok, dict) or a.ok.get("accepted") is not False:
            raise CheckFailed(f"{served}: a goal with an unknown field got {a.ok or a.err}")
        return _listed(ctx, e, _refused(served, str(a.ok.get("code")), str(a.ok.get("field"))))

    fn.__doc__ = f"{e.name} answers, or the gateway lists it unavailable with a reason."
    return fn


def _alias(e: Endpoint, alias: str) -> Callable[[Context], str]:
    def fn(ctx: Context) -> str:
        listed = next((x for x in ctx.info.endpoints if x.name == alias), None)
        if listed is None:
            raise CheckFailed(f"{alias} (the alias of {e.name}) is not in _gateway/info")
        a = ctx.goal_raw(alias, PROBE)
        if not isinstance(a.ok, dict) or a.ok.get("accepted") is not False:
            raise CheckFailed(f"{alias}: a goal with an unknown field got {a.ok or a.err}")
        detail = _refused(alias, str(a.ok.get("code")), str(a.ok.get("field")))
        return detail if listed.available else f"{detail}; {ctx.unavailable_reason(alias)}"

    fn.__doc__ = f"{alias}, the alias of {e.name}, answers as it does."
    return fn


for _e in ENDPOINTS:
    register(Check(f"endpoints.{_e.name}", _e.section, _answers(_e)))
    for _a in _e.aliases:
        if _e.kind != "act":
            raise RegistryError(f"{_a}: the catalog's aliases are of actions only")
        register(Check(f"endpoints.{_a}", f"{_e.section} (alias of {_e.name})", _alias(_e, _a)))
