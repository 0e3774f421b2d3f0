"""The transport's exceptions."""

from __future__ import annotations


class GoalRejected(Exception):
    """Raised by an ``accept`` callback (or seen by a client) when a goal is refused."""
