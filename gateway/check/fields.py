"""Small verdicts on message fields that several domains share: ranges, lengths,
quaternion norms, frame ids, stamps. Each raises CheckFailed naming the topic, the
field and the rule."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any, Final

from .context import Sample
from .registry import CheckFailed

#: Quaternions are of unit norm within this (ruling 4).
QUAT_TOL: Final = 1e-3


def finite_within(
    topic: str, field: str, values: Iterable[float], lo: float, hi: float, unit: str = ""
) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v) or not lo <= v <= hi:
            raise CheckFailed(f"{topic}: {field}[{i}] = {v} {unit} is outside [{lo:g}, {hi:g}]")


def length(topic: str, field: str, values: Sequence[Any], n: int) -> None:
    if len(values) != n:
        raise CheckFailed(f"{topic}: {field} has {len(values)} values, the document {n}")


def unit_quaternion(topic: str, field: str, q: Sequence[float]) -> None:
    norm = math.sqrt(sum(c * c for c in q))
    if not math.isfinite(norm) or abs(norm - 1.0) > QUAT_TOL:
        raise CheckFailed(f"{topic}: {field} has norm {norm:.6g}, not 1 within {QUAT_TOL:g}")


def ros_quaternion(topic: str, field: str, q: Any) -> None:
    unit_quaternion(topic, f"{field} (x, y, z, w)", (q.x, q.y, q.z, q.w))


def frame(topic: str, msg: Any, expected: str) -> None:
    got = msg.header.frame_id
    if expected and got != expected:
        raise CheckFailed(f"{topic}: header.frame_id {got!r}, the document {expected!r}")


def monotonic(s: Sample, strict: bool = True) -> None:
    """The stamps of a sample never go back (and, ``strict``, never repeat)."""
    st = [x for x in s.stamps if x >= 0]
    for i in range(1, len(st)):
        if st[i] < st[i - 1] or (strict and st[i] == st[i - 1]):
            raise CheckFailed(
                f"{s.name}: stamp {st[i]} ns after {st[i - 1]} ns (message {i} of {len(st)})"
            )


def messages(s: Sample, at_least: int = 1) -> list[Any]:
    if s.count < at_least:
        raise CheckFailed(f"{s.name}: {s.count} messages in the sample, {at_least} needed")
    return s.messages
