"""The checks of the conformance suite, each a small function registered with its name,
the place of the document it comes from and whether it moves the robot.

>>> @check("joints.names", "1. Low-level joints")              # doctest: +SKIP
... def names(ctx: Context) -> str:
...     '''/feedback/joint names the 20 joints in the document's order.'''
...     ...
...     return "20 joints in order"          # the detail of a pass

A check returns the detail of its pass, raises :class:`Skip` when it cannot run here
(with the reason) and :class:`CheckFailed` (or fails an ``assert``) when the gateway
does not do what the document says. ``motion`` checks move the arms, torso, neck, waist,
hands or grippers and run only with ``--allow-motion``; ``base`` checks drive the base
and run only with ``--allow-base``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    from .context import Context

CheckFn = Callable[["Context"], str]
NAME_RE: Final = re.compile(r"[a-z0-9_]+(\.[A-Za-z0-9_/\-]+)+")


class Skip(Exception):
    """The check cannot run against this gateway; the message says why."""


class CheckFailed(Exception):
    """The gateway does not do what the document says; the message says what it did."""


class RegistryError(ValueError):
    """A check declared twice, or with a name or document reference that breaks a rule."""


@dataclass(frozen=True)
class Check:
    """One registered check. ``name`` is ``domain.what`` (``joints.feedback_ranges``),
    ``doc`` the section of the document (or ruling, or wire contract section) it
    verifies."""

    name: str
    doc: str
    fn: CheckFn
    motion: bool = False
    base: bool = False

    def __post_init__(self) -> None:
        if not NAME_RE.fullmatch(self.name):
            raise RegistryError(
                f"check name {self.name!r} must be domain.what (lowercase domain, a dot, "
                "then letters, digits, _ / -)"
            )
        if not self.doc.strip():
            raise RegistryError(f"check {self.name}: doc must name the document's section")

    @property
    def domain(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def summary(self) -> str:
        """The first line of the function's docstring: what the check verifies."""
        return (self.fn.__doc__ or "").strip().split("\n", 1)[0]


#: Every check, in the order they run (registration order; read-only before motion).
REGISTRY: list[Check] = []


def register(c: Check) -> Check:
    if any(x.name == c.name for x in REGISTRY):
        raise RegistryError(f"check {c.name} is registered twice")
    REGISTRY.append(c)
    return c


def check(
    name: str, doc: str, *, motion: bool = False, base: bool = False
) -> Callable[[CheckFn], CheckFn]:
    """Register ``fn`` as the check ``name`` (see the module)."""

    def deco(fn: CheckFn) -> CheckFn:
        register(Check(name, doc, fn, motion=motion, base=base))
        return fn

    return deco
