"""The exit status of every ``rgw`` command: one number per outcome, so scripts can branch.

``argparse`` already exits 2 on a bad command line; every other refusal made before
anything is sent (an unknown name, a message that breaks a rule) uses the same number.
"""

from __future__ import annotations

from typing import Final

OK: Final = 0
"""It happened: the service answered, the goal succeeded, the topic printed."""
FAILED: Final = 1
"""It ran and failed: an action aborted or reported ``success: false``, a service failed."""
USAGE: Final = 2
"""Bad command line, unknown name or a message that breaks a rule; nothing was sent."""
CANCELED: Final = 3
"""The goal was canceled (Ctrl-C or another client)."""
REJECTED: Final = 4
"""The gateway refused the goal or the request (the reply names the field and the rule)."""
UNAVAILABLE: Final = 5
"""The gateway knows the name but cannot serve it now (backend, mode or not served)."""
NO_GATEWAY: Final = 6
"""No gateway answered at the locator (nothing listens there, or it is not a gateway)."""
TIMEOUT: Final = 7
"""Nothing came within ``--timeout``: no reply, no result, no message."""
CANNOT_SERVE: Final = 8
"""``rgw serve``/``rgw sim`` could not start: the port is in use, ``--listen`` is bad, or
the simulated cameras have no OpenGL (``rgw sim --no-cameras`` runs without them); or a
command's extra is not installed (``rgw sim`` without ``robot-gateway[sim]``, which the
line names: ``cli/extras.py``)."""

MEANINGS: Final = {
    OK: "succeeded",
    FAILED: "failed (an action aborted or reported success: false; a service failed)",
    USAGE: "usage error (bad arguments, unknown name, invalid message; nothing sent)",
    CANCELED: "canceled",
    REJECTED: "rejected by the gateway (goal or request refused)",
    UNAVAILABLE: "unavailable (the gateway cannot serve that now)",
    NO_GATEWAY: "no gateway at the locator",
    TIMEOUT: "timed out (--timeout)",
    CANNOT_SERVE: "could not start (port in use, bad --listen, no OpenGL, an extra missing)",
}


def epilog() -> str:
    """The exit-status table printed at the end of ``rgw --help``."""
    return "exit status:\n" + "\n".join(f"  {k}  {v}" for k, v in MEANINGS.items())


class CliError(Exception):
    """An outcome that ends the command: one line for a person, one exit status."""

    def __init__(self, message: str, code: int = USAGE) -> None:
        super().__init__(message)
        self.message = message
        self.code = code
