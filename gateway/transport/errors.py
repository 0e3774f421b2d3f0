"""Every exception of the project, in one tree with one argument order.

Each error carries ``code`` (a short machine-readable word), ``message`` (for people)
and ``field`` (the dotted path of the offending field, or ""), and is built as
``Error(code, message, field)``. All of them are importable from ``gateway.client``.

::

    GatewayError                      the root (schemas.GatewayError)
    ├── CommandError  (ValueError)    a Struct broke a rule when built in Python (schemas)
    ├── PayloadError  (ValueError)    a message or reply that cannot be accepted: it names
    │                                 the field and the rule; raised before anything is sent
    ├── ServiceError                  a service answered ``reply_err`` (code "unavailable",
    │                                 "bad_value", ...)
    ├── GoalRejected                  the gateway refused a goal (code "rejected")
    ├── GoalFailed                    a typed motion ended ABORTED or CANCELED (``.result``)
    │   └── GoalUnknown               its outcome is unknown: the gateway restarted (code
    │                                 "unknown_after_restart") or forgot it ("unknown_goal")
    ├── EndpointUnavailable           the gateway does not serve this part (e.g. a gripper
    │                                 on a robot with hands)
    ├── Timeout       (TimeoutError)  nothing answered in time, the gateway being there
    ├── StaleState                    the newest state is older than the bound you chose
    ├── ContractMismatch              the gateway speaks another major contract version
    ├── GatewayNotFound (ConnectionError)  the first connect found no gateway
    └── GatewayLost     (ConnectionError)  the gateway went away during a call, or is away
"""

from __future__ import annotations

from typing import Any

from schemas import CommandError, GatewayError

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
    "PayloadError",
    "ServiceError",
    "StaleState",
    "Timeout",
]


class PayloadError(GatewayError, ValueError):
    """A payload that cannot be accepted: ``code``, ``message`` and ``field`` (dotted path)."""


class ServiceError(GatewayError):
    """A service answered ``reply_err``: ``code``, ``message`` and ``field``."""


class GoalRejected(GatewayError):
    """A goal was refused before it started (by the gateway or an ``accept`` callback).

    ``GoalRejected(code, message, field)``; the one-argument form ``GoalRejected(reason)``
    (what an ``accept`` callback raises) means code ``"rejected"``.
    """

    def __init__(self, code: str, message: str | None = None, field: str = "") -> None:
        if message is None:
            code, message = "rejected", code
        super().__init__(code, message, field)


class GoalFailed(GatewayError):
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


class EndpointUnavailable(GatewayError):
    """The gateway does not serve this endpoint (its ``_gateway/info`` says unavailable)."""


class Timeout(GatewayError, TimeoutError):
    """Nothing answered (or no message came) within the timeout; code ``"timeout"``."""


class StaleState(GatewayError):
    """The newest state is older than the client's bound (``max_state_age``); code
    ``"stale_state"``. The client refuses to act on it rather than guess."""


class ContractMismatch(GatewayError):
    """The gateway's ``contract_version`` has another major number than this client's."""


class GatewayNotFound(GatewayError, ConnectionError):
    """The first connect found no gateway: the connection was refused (at once) or
    nothing answered ``_gateway/info`` within the timeout; code ``"not_found"``."""


class GatewayLost(GatewayError, ConnectionError):
    """The gateway went away: a call in flight raised this when its timeout ran out, or
    the client was told not to reconnect; code ``"lost"``."""
