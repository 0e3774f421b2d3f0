"""Running the suite: select checks by pattern, run each once, one outcome a check.

A pattern is a shell glob matched against the check's name (``joints.*``,
``*quaternion*``); a pattern without a wildcard also matches every check of that domain
(``--only base`` runs ``base.*``). Motion checks run only with ``allow_motion`` and base
checks only with ``allow_base``: otherwise they are skipped, saying which flag would run
them.
"""

from __future__ import annotations

import fnmatch
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Final, Literal

from ..transport.errors import GatewayError
from .context import Context
from .registry import REGISTRY, Check, CheckFailed, Skip

Status = Literal["pass", "fail", "skip"]
STATUSES: Final = ("pass", "fail", "skip")


@dataclass(frozen=True)
class Outcome:
    """One row of the report."""

    name: str
    doc: str
    status: Status
    detail: str
    seconds: float
    motion: bool = False
    base: bool = False


def matches(name: str, pattern: str) -> bool:
    if any(c in pattern for c in "*?["):
        return fnmatch.fnmatchcase(name, pattern)
    return name == pattern or name.startswith(pattern + ".")


def select(
    only: Sequence[str] = (), skip: Sequence[str] = (), checks: Iterable[Check] | None = None
) -> list[Check]:
    """The checks ``only`` selects (all when empty), less those ``skip`` names."""
    out = []
    for c in REGISTRY if checks is None else checks:
        if only and not any(matches(c.name, p) for p in only):
            continue
        if any(matches(c.name, p) for p in skip):
            continue
        out.append(c)
    # read-only checks first, then motion, then the base: a motion check that fails
    # leaves the read-only verdicts untouched
    return sorted(out, key=lambda c: (c.base, c.motion))


def run_one(ctx: Context, c: Check) -> Outcome:
    def out(status: Status, detail: str, t0: float) -> Outcome:
        return Outcome(
            c.name, c.doc, status, detail, time.monotonic() - t0, motion=c.motion, base=c.base
        )

    t0 = time.monotonic()
    if c.motion and not ctx.options.allow_motion:
        return out("skip", "moves the robot: run with --allow-motion", t0)
    if c.base and not ctx.options.allow_base:
        return out("skip", "drives the base: run with --allow-base", t0)
    try:
        detail = c.fn(ctx)
    except Skip as e:
        return out("skip", str(e), t0)
    except (CheckFailed, AssertionError) as e:
        return out("fail", str(e) or "failed", t0)
    except GatewayError as e:
        return out("fail", f"{e.code}: {getattr(e, 'message', None) or e}", t0)
    except Exception as e:  # a check's own bug, or the gateway's: a failed row either way
        where = traceback.extract_tb(e.__traceback__)[-1]
        return out("fail", f"{type(e).__name__}: {e} (at {where.name}:{where.lineno})", t0)
    return out("pass", detail or "", t0)


def run(
    ctx: Context,
    checks: Sequence[Check],
    on_outcome: Callable[[Outcome], None] | None = None,
) -> list[Outcome]:
    """Run ``checks`` in order; ``on_outcome`` sees each row as it is made."""
    outcomes = []
    for c in checks:
        o = run_one(ctx, c)
        outcomes.append(o)
        if on_outcome is not None:
            on_outcome(o)
    return outcomes
