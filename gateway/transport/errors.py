"""Every exception of the project, in one tree grouped by what a caller can do.

Each error carries ``code`` (a short machine-readable word), ``message`` (for people)
and ``field`` (the dotted path of the offending field, or ""), and is built as
``Error(code, message, field)``. All of them are importable from ``gateway.client``.
As httpx's (``RequestError`` / ``HTTPStatusError``), four groups say what to do:

::

    GatewayError                        the root (schemas.GatewayError)
    ├── InputError (ValueError)         your input is bad: fix the call (nothing was sent)
    │   ├── CommandError                a Struct broke a rule when built in Python (schemas)
    │   ├── PayloadError                a message or reply that cannot be accepted: it names
    │   │                               the field and the rule
    │   └── UnknownName (KeyError)      no endpoint nor gateway topic of that name
    ├── Refused                         the robot refused, or could not do it: read code and
    │   │                               message; retrying the same call changes nothing
    │   ├── ServiceError                a service answered ``reply_err`` ("unavailable", ...)
    │   ├── GoalRejected                the gateway refused a goal (code "rejected", ...)
    │   ├── GoalFailed                  a typed motion ended ABORTED or CANCELED (``.result``)
    │   │   └── GoalUnknown             its outcome is unknown ("unknown_after_restart",
    │   │                               "unknown_goal"): read the state before going on
    │   └── EndpointUnavailable         the gateway does not serve this part
    ├── LinkError                       the link to the gateway failed: check it, try again
    │   ├── GatewayNotFound (ConnectionError)  the first connect found no gateway
    │   ├── GatewayLost     (ConnectionError)  it went away during a call, or is away
    │   ├── StaleState                  the newest state is older than the bound you chose
    │   └── ContractMismatch            the gateway speaks another major contract version
    └── Timeout (TimeoutError)          nothing answered in time, the gateway being there
"""

from __future__ import annotations

from typing import Any

from schemas import CommandError, GatewayError, InputError

__all__ = [
    "CommandError",
    "ContractMismatch",
    "EndpointUnavailable",
    "GatewayError",
    "GatewayLost",
    "GatewayNotFound",
    "GoalFailed",
    "GoalRejected",
    "GoalUnknown",
    "InputError",
    "LinkError",
    "PayloadError",
    "Refused",
    "ServiceError",
    "StaleState",
    "Timeout",
    "UnknownName",
]


class Refused(GatewayError):
    """The robot (its gateway) refused the call or could not do it: ``code`` and
    ``message`` say why; the same call again changes nothing."""


class LinkError(GatewayError):
    """The link to the gateway failed (none found, lost, too old a state, another
    contract): check the gateway and the network, then try again."""


class PayloadError(InputError):
    """A payload that cannot be accepted: ``code``, ``message`` and ``field`` (dotted path)."""


class ServiceError(Refused):
    """A service answered ``reply_err``: ``code``, ``message`` and ``field``."""


class GoalRejected(Refused):
    """A goal was refused before it started (by the gateway or an ``accept`` callback).

    ``GoalRejected(code, message, field)``; the one-argument form ``GoalRejected(reason)``
    (what an ``accept`` callback raises) means code ``"rejected"``.
    """

    def __init__(self, code: str, message: str | None = None, field: str = "") -> None:
        if message is None:
            code, message = "rejected", code
        super().__init__(code, message, field)


class GoalFailed(Refused):
    """A motion ended without success: code ``"aborted"`` or ``"canceled"``; ``result``
    is the action's Result (its ``message`` says why) and ``status`` the final status."""

    def __init__(
        self, code: str, message: str, field: str = "", result: Any = None, status: int = 0
    ) -> None:
        super().__init__(code, message, field)
        self.result = result
        self.status = status


class GoalUnknown(GoalFailed):
    """The outcome of a goal cannot be known: the gateway restarted while it ran (code
    ``"unknown_after_restart"``) or no longer remembers it (``"unknown_goal"``). The robot
    may or may not have finished the motion: read the state before going on."""


class UnknownName(InputError, KeyError):
    """A name that is neither an endpoint of the interface nor a topic of the gateway's
    own (``schemas.GATEWAY_TOPICS``); code ``"unknown_name"``, with the nearest names.
    A KeyError too, as a lookup by name that found nothing."""

    def __str__(self) -> str:  # a KeyError would print its message quoted
        return self.message


class EndpointUnavailable(Refused):
    """The gateway does not serve this endpoint (its ``_gateway/info`` says unavailable)."""


class Timeout(GatewayError, TimeoutError):
    """Nothing answered (or no message came) within the timeout; code ``"timeout"``."""


class StaleState(LinkError):
    """The newest state is older than the client's bound (``max_state_age``); code
    ``"stale_state"``. The client refuses to act on it rather than guess."""


class ContractMismatch(LinkError):
    """The gateway's ``contract_version`` has another major number than this client's."""


class GatewayNotFound(LinkError, ConnectionError):
    """The first connect found no gateway: the connection was refused (at once) or
    nothing answered ``_gateway/info`` within the timeout; code ``"not_found"``."""


class GatewayLost(LinkError, ConnectionError):
    """The gateway went away: a call in flight raised this when its timeout ran out, or
    the client was told not to reconnect; code ``"lost"``."""
