"""Names checked before anything waits: against the catalog, then the gateway's info.

A typo gets "did you mean" (difflib) instead of a silent wait; a name of the wrong kind
says which command takes it; a name the gateway lists as unavailable fails at once.
"""

from __future__ import annotations

from typing import Final

from schemas import BY_NAME, GATEWAY_TOPICS, Endpoint, GatewayInfo, GatewayTopic, gateway_topic

from .exitcodes import UNAVAILABLE, USAGE, CliError
from .inputs import suggest

KIND_WORD: Final = {"pub": "topic", "sub": "command topic", "srv": "service", "act": "action"}
ARTICLE: Final = {"pub": "a", "sub": "a", "srv": "a", "act": "an"}
COMMAND_FOR: Final = {
    "pub": "rgw echo",
    "sub": "rgw pub",
    "srv": "rgw call",
    "act": "rgw action",
}
#: Keys that are no endpoint of the document but that ``rgw echo`` can follow.
EXTRA_TOPICS: Final = tuple(t.name for t in GATEWAY_TOPICS)


def canonical(name: str) -> str:
    n = name.strip()
    if n.strip("/") in ("_gateway/events", "clock"):
        return n.strip("/") if n.strip("/") == "_gateway/events" else "/clock"
    return n if n.startswith("/") else "/" + n


def endpoint(name: str, kinds: tuple[str, ...]) -> Endpoint:
    """The catalog entry of ``name`` if it is one of ``kinds``; CliError otherwise."""
    n = canonical(name)
    e = BY_NAME.get(n)
    want = " or ".join(KIND_WORD[k] for k in kinds)
    if e is None:
        pool = [x for x, ep in BY_NAME.items() if ep.kind in kinds]
        if "pub" in kinds:
            pool += list(EXTRA_TOPICS)
        hint = suggest(n, pool) or suggest(n, list(BY_NAME))
        raise CliError(f"{name}: no {want} of that name{hint} (see `rgw list`)", USAGE)
    if e.kind not in kinds:
        raise CliError(
            f"{name} is {ARTICLE[e.kind]} {KIND_WORD[e.kind]}, not {ARTICLE[kinds[0]]} {want}; "
            f"use `{COMMAND_FOR[e.kind]} {name}`",
            USAGE,
        )
    return e


def check_served(name: str, e: Endpoint, info: GatewayInfo) -> None:
    """UNAVAILABLE when the gateway does not serve ``e`` or lists it as unavailable."""
    for ep in info.endpoints:
        if ep.plain_name == e.name or ep.name == e.name or ep.name == canonical(name):
            if not ep.available:
                raise CliError(
                    f"{name}: not available on this gateway (backend {info.backend!r}); "
                    "try `rgw sim`, or see `rgw info`",
                    UNAVAILABLE,
                )
            return
    raise CliError(
        f"{name}: this gateway (backend {info.backend!r}) does not serve it (see `rgw info`)",
        UNAVAILABLE,
    )


def own_topic(name: str) -> GatewayTopic | None:
    """The gateway topic ``name`` names (``/map``, ``_gateway/navigation``,
    ``_sim/ground_truth``), None for an endpoint of the document or an unknown name."""
    return None if canonical(name) in BY_NAME else gateway_topic(name)


def check_published(name: str, topic: GatewayTopic, info: GatewayInfo) -> None:
    """UNAVAILABLE when the gateway says it does not publish ``topic`` (a gateway before
    1.21 says nothing: then it is followed, as any name)."""
    if info.topics and topic.name not in info.topics:
        raise CliError(
            f"{name}: this gateway (backend {info.backend!r}) does not publish it; it "
            f"publishes {', '.join(info.topics)} (see `rgw info`)",
            UNAVAILABLE,
        )
