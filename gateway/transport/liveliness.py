"""Liveliness tokens followed: who is there, and what to do when one vanishes.

The gateway declares ``_gateway/alive`` (clients follow it, :mod:`gateway.client.connection`);
a client that asked for ``stop_on_loss`` declares ``_client/<id>/stop_on_loss``, which the
gateway follows with :func:`watch` to hold the robot when that client vanishes.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import zenoh

log = logging.getLogger("robot_gateway.transport")


def watch(
    session: zenoh.Session, key: str, on_gone: Callable[[str], None], closed: Callable[[], bool]
) -> Any:
    """Follow the liveliness tokens matching ``key``, those already there included:
    ``on_gone(token_key)`` runs when one disappears (its session closed, its process
    died, or its link was silent for Zenoh's lease), unless ``closed()``. It runs on
    Zenoh's thread and at once, not behind service queries on a worker pool: keep it
    short. Returns the liveliness subscriber (undeclare it to stop)."""

    def on_sample(sample: zenoh.Sample) -> None:
        token = str(sample.key_expr)
        if sample.kind != zenoh.SampleKind.DELETE:
            log.info("liveliness token %s declared", token)
            return
        if closed():
            return
        try:
            on_gone(token)
        except Exception:
            log.exception("handling the loss of %s failed", token)

    return session.liveliness().declare_subscriber(key, on_sample, history=True)
