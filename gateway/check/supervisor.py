"""Section 6, system state: the supervisor's status and refusals of modes a goal may
not target. Changing the mode is not checked: it starts and stops the navigation nodes
of a robot that may be working."""

from __future__ import annotations

from schemas import SYSTEM_MODES

from .context import Context
from .fields import messages
from .registry import CheckFailed, check

Y = "6. System state"
STATUS = "/supervisor/system_status"
CHANGE = "/supervisor/change_system_mode"


@check("supervisor.status", f"{Y} (SystemStatus, SystemMode)")
def status(ctx: Context) -> str:
    """The current and start-up modes are modes of the document, named as it names them."""
    ctx.need(STATUS)
    ms = messages(ctx.sample(STATUS))
    for m in ms:
        for f in ("current_mode", "startup_mode"):
            mode = getattr(m, f)
            if SYSTEM_MODES.get(mode.mode) != mode.mode_name:
                raise CheckFailed(f"{STATUS}: {f} {mode.mode} named {mode.mode_name!r}")
    m = ms[-1]
    return f"current {m.current_mode.mode_name}, start-up {m.startup_mode.mode_name}"


@check("supervisor.refuse_mode", f"{Y} (a goal may target 1-4)")
def refuse_mode(ctx: Context) -> str:
    """A change_system_mode goal to STANDBY (99) is refused naming target_mode.mode."""
    with ctx.still("a refused mode change"):
        a = ctx.goal_raw(CHANGE, b'{"target_mode": {"mode": 99}}')
    r = a.ok if isinstance(a.ok, dict) else {}
    if r.get("accepted") is not False:
        raise CheckFailed(f"got {a.ok or a.err}")
    if r.get("code") != "bad_enum" or r.get("field") != "target_mode.mode":
        raise CheckFailed(f"[{r.get('code')}] field {r.get('field')!r}; bad_enum target_mode.mode")
    return f"[bad_enum] {r.get('message')}"
