"""The bridge's publishers and subscriptions without rclpy's QoS event handlers.

rclpy gives every publisher and subscription default handlers that log an incompatible
QoS or type; each is a waitable that the MultiThreadedExecutor adds to its wait set, in
Python, every time it looks for a callback to run. On the stand-in (``rgw sim --names
plain --no-cameras``) the bridge's node had 92 of them beside the 36 entities that do
work (22 services, 10 subscriptions, 4 action servers), 2 now; a service call through
the bridge took 16.9 ms at the median against 7.7 ms without them (load 14-16,
docs/performance.md). The topics a
reliable subscriber would not match (best effort) are named in the bridge's log at
start-up instead.
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks


def quiet_publisher() -> PublisherEventCallbacks:
    """Event callbacks for a publisher: none (see the module)."""
    return PublisherEventCallbacks(use_default_callbacks=False)


def quiet_subscription() -> SubscriptionEventCallbacks:
    """As :func:`quiet_publisher`, for a subscription."""
    return SubscriptionEventCallbacks(use_default_callbacks=False)
